"""The batch summary relayid writes carries page CRCs, and reading it back verifies them."""

from __future__ import annotations

import pytest

pq = pytest.importorskip("pyarrow.parquet")


def test_a_damaged_summary_page_is_one_line_naming_the_file(tmp_path):
    import pyarrow as pa

    from relayid.errors import ReaderError
    from relayid.frames import read_summary

    path = tmp_path / "summary.parquet"
    values = [0.1 * i for i in range(2000)]
    pq.write_table(pa.table({"Kp": values}), path, write_page_checksum=True, compression="none")
    assert list(read_summary(tmp_path)["Kp"]) == values
    data = bytearray(path.read_bytes())
    data[2000] ^= 0x01  # one bit of a value: byte 2000 of 16,000 plain doubles after the magic
    path.write_bytes(bytes(data))
    with pytest.raises(ReaderError, match=r"summary\.parquet: not a readable summary"):
        read_summary(tmp_path)
