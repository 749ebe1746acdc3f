"""The decoder of one channel/connection (:func:`make_decoder`), cached by its encoding and
message definition."""

from __future__ import annotations

from ..decoding import Decoder, Unsupported
from ..jsonmsg import JsonDecoder
from ..msgdefs import RosDecoder, parse_definitions
from ..protobuf import ProtobufDecoder

_DECODER_CACHE: dict[tuple[str, str, str, bytes], Decoder] = {}


#: the largest ROS message definition parsed [bytes] (with all its dependencies a large one is
#: tens of KB)
DEFINITION_LIMIT = 256 << 10


def make_decoder(encoding: str, msgtype: str, schema_encoding: str, schema: bytes) -> Decoder:
    """The decoder of one channel/connection.

    Raises
    ------
    Unsupported
        With the reason (unknown encoding, missing definition ...).
    """
    key = (encoding, msgtype, schema_encoding, bytes(schema))
    dec = _DECODER_CACHE.get(key)
    if dec is not None:
        return dec
    if encoding in ("cdr", "ros1"):
        if len(schema) > DEFINITION_LIMIT:  # rosbags' parser: ~20 us a byte (3 MB: a minute)
            raise Unsupported(
                f"the message definition of {msgtype} is {len(schema)} bytes, over relayid's"
                f" limit of {DEFINITION_LIMIT}"
            )
        try:
            text = bytes(schema).decode("utf-8")
        except UnicodeDecodeError:
            raise Unsupported("the message definition is not UTF-8 text") from None
        try:
            types = parse_definitions(msgtype, schema_encoding, text)
        except Exception as err:  # rosbags' parser errors
            msg = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise Unsupported(f"cannot parse the message definition of {msgtype} ({msg})") from err
        dec = RosDecoder(msgtype, types, ros1=encoding == "ros1")
    elif encoding == "json":
        dec = JsonDecoder()
    elif encoding == "protobuf":
        dec = ProtobufDecoder(msgtype, bytes(schema))
    else:
        raise Unsupported(
            f"message encoding {encoding!r} cannot be decoded (relayid reads cdr, ros1, json and"
            " protobuf)"
        )
    _DECODER_CACHE[key] = dec
    return dec
