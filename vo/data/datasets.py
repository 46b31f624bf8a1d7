"""The ``synthetic`` dataset plugin of `vo.registry.DATASETS`.

Every dataset plugin builds a `vo.data.sequence.SequenceSource` from the dataset-specific
keys of a data config (``conf/data/<name>.yaml``); the window, batching and cache keys are
the data module's. The loaders register themselves as they are, their ``__init__`` arguments
being the config's keys: ``kitti`` (`vo.data.kitti.KittiSource`), ``tum``
(`vo.data.tum.TumSource`), ``video`` and ``images`` (`vo.data.video`). ``synthetic`` is a
factory, since it generates the data set (once) before a loader reads it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from vo.data.kitti import KittiSource
from vo.data.sequence import ImageSequence
from vo.data.tum import TumSource
from vo.errors import ConfigError
from vo.registry import DATASETS


class SyntheticSource:
    """A generated dataset read by the real KITTI or TUM loader, with a default split.

    The last ``held_out`` generated sequences are the validation and test sequences and
    the others the training ones, so the split follows ``data.sequences``.
    """

    def __init__(self, inner: KittiSource | TumSource, held_out: int) -> None:
        names = inner.sequence_names()
        if not 1 <= held_out < len(names):
            raise ConfigError(
                f"data.held_out = {held_out} with {len(names)} generated sequences; expected "
                "1 <= held_out < data.sequences so that both splits have a sequence"
            )
        self.inner = inner
        self.root = inner.root
        self.trajectory_format = inner.trajectory_format
        self.plot_plane = inner.plot_plane
        self._split = {"train": names[:-held_out], "val": names[-held_out:]}
        self._split["test"] = self._split["val"]

    def sequence_names(self) -> list[str]:
        """The generated sequences, sorted."""
        return self.inner.sequence_names()

    def default_sequences(self, split: str) -> list[str]:
        """Sequence names of ``split`` (``train``, ``val`` or ``test``)."""
        return list(self._split[split])

    def load(self, name: str, require_poses: bool = True) -> ImageSequence:
        """Read a generated sequence with the layout's real loader."""
        return self.inner.load(name, require_poses)


@DATASETS.register(
    "synthetic", "generated street (KITTI layout) or room (TUM layout) sequences, made on first use"
)
def synthetic(
    root: str,
    layout: str,
    sequences: int,
    frames: int,
    seed: int,
    render_height: int,
    render_width: int,
    held_out: int,
    hard: Mapping[str, Any] | None = None,
) -> SyntheticSource:
    """Generate (once) and read a synthetic dataset; see `vo.data.synthetic`.

    ``root`` is the generated dataset's own folder: one folder per set of parameters. With
    hard frames (``hard``: ``rate`` > 0 and ``kinds``, `vo.data.synthetic.hard`) the dataset
    is generated beside it instead, in ``<root>_hard<rate>[-<kinds>]``, so the clean one keeps
    its folder. A data config without ``hard`` (an older checkpoint's) means none.
    """
    # Imported here: the renderer is only needed when this plugin is used.
    from vo.data.synthetic import ensure_dataset
    from vo.data.synthetic.hard import HardSettings

    settings = HardSettings.from_config(hard)
    path = Path(root)
    path = path.with_name(path.name + settings.folder_suffix())
    path = ensure_dataset(
        path, layout, sequences, frames, seed, render_height, render_width, hard=settings
    )
    if layout == "kitti":
        return SyntheticSource(KittiSource(path, camera="image_2"), held_out)
    return SyntheticSource(TumSource(path), held_out)
