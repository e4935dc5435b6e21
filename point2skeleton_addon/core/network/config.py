"""Network configurations. ``PAPER`` follows the paper's appendix; ``CPU`` is the bundled one."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass(frozen=True)
class LevelConfig:
    """One multi-scale-grouping set-abstraction level of the PointNet++ encoder."""

    npoint: int
    radii: tuple[float, ...]
    nsamples: tuple[int, ...]
    mlps: tuple[tuple[int, ...], ...]


@dataclass(frozen=True)
class ModelConfig:
    """Sizes of the skeletal point network and the graph auto-encoder.

    ``input_points`` is K, ``skeletal_points`` is N. The convex combination runs over the
    ``levels[-1].npoint`` points K' of the last level. Radii are in the normalized frame,
    where the input's bounding box spans [-1, 1] along its longest axis.
    """

    name: str
    input_points: int
    skeletal_points: int
    levels: tuple[LevelConfig, ...]
    head: tuple[int, ...]
    gcn: tuple[int, ...] = field(default=(256,) * 6 + (128,) * 5 + (64,))
    dropout: float = 0.2

    @property
    def context_points(self) -> int:
        return self.levels[-1].npoint

    @property
    def feature_dim(self) -> int:
        return sum(m[-1] for m in self.levels[-1].mlps)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> ModelConfig:
        levels = tuple(
            LevelConfig(
                npoint=lv["npoint"],
                radii=tuple(lv["radii"]),
                nsamples=tuple(lv["nsamples"]),
                mlps=tuple(tuple(m) for m in lv["mlps"]),
            )
            for lv in d["levels"]
        )
        return cls(**{**d, "levels": levels, "head": tuple(d["head"]), "gcn": tuple(d["gcn"])})


PAPER = ModelConfig(
    name="paper",
    input_points=2000,
    skeletal_points=100,
    levels=(
        LevelConfig(768, (0.1, 0.2), (16, 32), ((16, 16, 32), (32, 32, 64))),
        LevelConfig(384, (0.2, 0.4), (16, 32), ((64, 64, 128), (64, 96, 128))),
        LevelConfig(128, (0.4, 0.6), (16, 32), ((128, 196, 256), (128, 196, 256))),
        LevelConfig(64, (0.6, 0.8), (16, 32), ((256, 256, 512), (256, 384, 512))),
    ),
    head=(512, 256, 256, 128),
)

CPU = ModelConfig(
    name="cpu",
    input_points=2000,
    skeletal_points=100,
    levels=(
        LevelConfig(512, (0.08, 0.16), (8, 16), ((16, 32), (16, 32))),
        LevelConfig(384, (0.16, 0.32), (8, 16), ((48, 64), (48, 64))),
        LevelConfig(320, (0.32, 0.5), (8, 16), ((96, 96), (96, 96))),
        LevelConfig(256, (0.5, 0.8), (8, 16), ((128, 128), (128, 128))),
    ),
    head=(256, 256, 128, 128),
    gcn=(128,) * 6 + (96,) * 5 + (64,),
)

CONFIGS = {c.name: c for c in (PAPER, CPU)}
