"""Datasets: KITTI odometry and TUM RGB-D loaders, synthetic sequences, windows, the data module.

Modules: `sequence` (the loaded-sequence record), `kitti`, `tum`, `images` (decode, resize,
normalise), `windows` (window arithmetic and the dataset), `augment`, `cache` (decoded-frame
cache), `datasets` (registry plugins), `datamodule` (`VODataModule`) and `synthetic`.
"""
