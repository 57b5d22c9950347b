"""Reading recorded bags for the offline analysis (pure Python + numpy + mcap; no rclpy).

Two decoders of the stamped-named-vector topics (``sensor_msgs/msg/JointState``, see
msg_configs/topics.yaml), which must give identical arrays (a test checks it):

* **fast** (default): the raw CDR bytes of every message of a topic are decoded in bulk with
  numpy (:mod:`.cdr`), after one template message was checked against rosbags' deserializer; a
  message of another layout is decoded on its own by rosbags (``VectorSeries.n_fallback``).
  For MCAP storage (what the recorder writes) the bytes come straight from the file's chunks
  via their message indexes (memory-mapped; chunks decompressed and CRC-checked by the mcap
  library), skipping every other topic: complete files through mcap's summary
  (:mod:`.mcap_index`), cut-off ones through this package's own record scan (:mod:`.recover`).
  Other storage (sqlite3, whole-file compression) feeds the same bulk decoder from rosbags'
  ``AnyReader``.
* **slow** (``slow=True``): ``rosbags.highlevel.AnyReader`` and its deserializer, message by
  message.

Damaged input raises :class:`BagError` (one line, meant for the user). A truncated MCAP file
(recording cut off: no footer/summary, a record running past the end of the file) raises
:class:`TruncatedBagError`, which says what is recoverable: every chunk that is complete up to
the cut. ``Bag(path, recover=True)`` reads those chunks (and nothing of the incomplete one).

The parts: errors, locate (the storage files), mcap_index / recover (an MCAP file, complete
or cut off) on chunk_data and records (a chunk's bytes, message records in bulk), cdr (the
bulk decoder), deserialize (rosbags' deserializer), vectors (the arrays), bag (the Bag).
"""
from .bag import Bag, Progress, TopicInfo
from .cdr import CDR_LE, JointStateLayout
from .deserialize import JOINT_STATE, deserialize_cdr
from .errors import BagError, Recoverable, TruncatedBagError
from .locate import MCAP_MAGIC, SQLITE_MAGIC
from .vectors import VectorSeries

__all__ = [
    "CDR_LE", "JOINT_STATE", "MCAP_MAGIC", "SQLITE_MAGIC",
    "Bag", "BagError", "JointStateLayout", "Progress", "Recoverable", "TopicInfo",
    "TruncatedBagError", "VectorSeries", "deserialize_cdr",
]
