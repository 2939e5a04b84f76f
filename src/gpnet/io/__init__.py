"""The I/O layer: atomic file and folder writes, the rule for outputs, hashing, JSON sidecars.

Only this package and the documented readers/writers of each stage touch the file system.
"""

from gpnet.io.atomic import atomic_directory, atomic_write, atomic_write_bytes, atomic_write_text, write_json
from gpnet.io.hashing import file_sha256, bytes_sha256
from gpnet.io.outputs import check_output_file, check_output_folder, output_folder

__all__ = [
    "atomic_directory",
    "atomic_write",
    "atomic_write_bytes",
    "atomic_write_text",
    "write_json",
    "check_output_file",
    "check_output_folder",
    "output_folder",
    "file_sha256",
    "bytes_sha256",
]
