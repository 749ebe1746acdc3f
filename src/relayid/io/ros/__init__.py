"""The ROS/MCAP wing of the readers: MCAP files, ROS 1 bags and ROS 2 bags.

Containers: :mod:`.mcap`, :mod:`.bag1` (ROS 1 ``.bag``), :mod:`.bag2` (ROS 2 bag folders and
storage files, SQLite storage in :mod:`.db3`); each has ``sniff``/``read``/``list_signals`` with
the signature of :class:`relayid.io._base.Reader`.  Message decoding: :mod:`.msgdefs` (ROS 1 /
ROS 2 definitions and the bulk walkers of CDR and ROS 1 payloads), :mod:`.protobuf`,
:mod:`.jsonmsg`, sharing :mod:`.decoding` (where the ``BULK`` switch lives).  :mod:`.streams`
turns the streams of raw messages of any container into signals and a ``Recording``;
:mod:`.topics` lists every topic of a file, numeric or not.
"""
