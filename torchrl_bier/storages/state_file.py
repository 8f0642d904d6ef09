"""A replay-buffer piece's ``dumps`` / ``loads`` as its ``state_dict`` in one JSON file of
the folder TorchRL's ``rb.dumps(path)`` hands it (BIER's sampler and writer).

Examples:
    >>> import tempfile
    >>> from torchrl_bier.writers import BIERWriter
    >>> writer = BIERWriter()
    >>> writer._write_count = 7
    >>> folder = tempfile.mkdtemp()
    >>> writer.dumps(folder)
    >>> other = BIERWriter()
    >>> other.loads(folder)
    >>> other.state_dict(), BIERWriter.state_file
    ({'_write_count': 7}, 'metadata.json')
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import ClassVar

__all__ = ["JsonStateFile"]


class JsonStateFile:
    """Mixin (before TorchRL's ``Sampler`` or ``Writer`` in the bases): ``dumps`` writes
    ``state_dict()`` to ``path / state_file`` as JSON, ``loads`` reads it back with
    ``load_state_dict``. ``state_file`` is the class's file name."""

    #: The file's name in the folder.
    state_file: ClassVar[str]

    def dumps(self, path) -> None:
        path = Path(path)
        path.mkdir(exist_ok=True)
        with open(path / self.state_file, "w") as file:
            json.dump(self.state_dict(), file)

    def loads(self, path) -> None:
        with open(Path(path) / self.state_file) as file:
            self.load_state_dict(json.load(file))
