"""A run's recordings: a ROS 2 bag (MCAP) of every topic, and the time series as CSV.

:class:`BagWriter` stores the messages as they came off the wire (CDR bytes), what
``ros2 bag record`` stores; ``ros2 bag info`` and ``ros2 bag play`` read the result.
:func:`write_csv` writes the per-period columns of a run's record.
"""

import csv
from pathlib import Path
import shutil

#: rosbag2 metadata version written (the one ROS 2 Jazzy's rosbag2 writes and reads).
BAG_VERSION = 8


def message_type_name(msg_type):
    """The ROS 2 type name of a message class: ``JointState`` -> ``sensor_msgs/msg/JointState``.

    >>> message_type_name(type('JointState', (), {'__module__': 'sensor_msgs.msg._joint_state'}))
    'sensor_msgs/msg/JointState'
    """
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


class BagWriter:
    """A ROS 2 bag (rosbag2 directory, MCAP storage, zstd chunks) of a run, via ``rosbags``.

    ``topics`` maps each topic name to its message class; :meth:`write` takes the CDR bytes as
    they came off the wire (what ``ros2 bag record`` stores). Use as a context manager.
    An existing bag at ``path`` (a directory with ``metadata.yaml``) is replaced; any other
    existing path is refused.
    """

    def __init__(self, path, topics):
        from rosbags.rosbag2 import Writer
        from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
        from rosbags.typesys import get_typestore, Stores

        self.path = Path(path)
        if self.path.exists():
            if not (self.path / 'metadata.yaml').is_file():
                raise FileExistsError(f'{self.path}: exists and is not a bag; not overwriting')
            shutil.rmtree(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        store = get_typestore(Stores.ROS2_JAZZY)
        self._connections = {
            topic: self._writer.add_connection(topic, message_type_name(msg_type),
                                               typestore=store)
            for topic, msg_type in sorted(topics.items())}
        #: Messages written per topic.
        self.counts = dict.fromkeys(self._connections, 0)

    def write(self, topic, stamp_ns, data):
        """Append one serialised message of ``topic`` logged at ``stamp_ns`` (ns)."""
        self._writer.write(self._connections[topic], int(stamp_ns), bytes(data))
        self.counts[topic] += 1

    def close(self):
        """Finish the file and write ``metadata.yaml``."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self):
        """Write inside a ``with`` block; :meth:`close` on exit."""
        return self

    def __exit__(self, *exc):
        """Close the bag."""
        self.close()


def write_csv(record, path, columns):
    """Write the time series ``columns`` of a run's record as CSV with a header row.

    ``record`` maps each column name to its list of floats (one per control period); the
    values are written with 9 significant digits.
    """
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        for row in zip(*(record[name] for name in columns)):
            writer.writerow([f'{value:.9g}' for value in row])
