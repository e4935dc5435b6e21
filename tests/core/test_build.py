"""The extension build's per-target dependency resolution (tools/build_extension.py), offline."""

from __future__ import annotations

from packaging.requirements import Requirement

from tools import build_extension as be

# torch 2.13.0's Requires-Dist, as in its wheels' METADATA (the same for every platform's wheel)
TORCH_REQUIRES = [
    "filelock",
    "typing-extensions>=4.10.0",
    "setuptools>=77.0.3",
    "sympy>=1.13.3",
    "networkx>=2.5.1",
    "jinja2",
    "fsspec>=0.8.5",
    "cuda-toolkit[cublas,cudart,cufft,cufile,cupti,curand,cusolver,cusparse,nvjitlink,nvrtc,nvtx]==13.0.3; "
    'platform_system == "Linux"',
    'cuda-bindings<14,>=13.0.3; platform_system == "Linux" and python_version < "3.15"',
    'nvidia-cudnn-cu13==9.20.0.48; platform_system == "Linux"',
    'nvidia-nccl-cu13==2.29.7; platform_system == "Linux"',
    'triton==3.7.1; platform_system == "Linux" and python_version < "3.15"',
    'optree>=0.13.0; extra == "optree"',
]
PURE = {"filelock", "typing-extensions", "setuptools", "sympy", "networkx", "jinja2", "fsspec"}


def names(reqs):
    return {r.name for r in reqs}


def test_windows_and_macos_torch_needs_no_gpu_wheels_for_either_python():
    reqs = [Requirement(r) for r in TORCH_REQUIRES]
    for platform in ("windows-x64", "macos-arm64"):
        for python in be.PYTHONS:
            got = be.for_target(reqs, platform, python)
            assert names(got) == PURE and not be.gpu_requirements(got), (platform, python)


def test_the_linux_torch_of_the_index_is_recognized_as_a_gpu_build():
    """Evaluated on the target, not on this machine: Linux gets the CUDA requirements, so the
    build refuses that wheel and the Linux zips without a '+cpu' wheel use numpy inference."""
    reqs = [Requirement(r) for r in TORCH_REQUIRES]
    for platform in ("linux-x64", "linux-arm64"):
        gpu = names(be.gpu_requirements(be.for_target(reqs, platform, "3.13")))
        assert {"nvidia-cudnn-cu13", "triton", "cuda-toolkit"} <= gpu
    assert "linux-arm64" not in be.TORCH_CPU and be.TORCH_CPU["linux-x64"] == "+cpu"


def test_platform_only_dependencies_follow_the_target():
    tqdm = [
        Requirement('colorama; platform_system == "Windows"'),
        Requirement('importlib-metadata; python_version < "3.8"'),
    ]
    assert names(be.for_target(tqdm, "windows-x64", "3.11")) == {"colorama"}
    assert names(be.for_target(tqdm, "macos-arm64", "3.13")) == set()


def test_every_target_has_tags_markers_and_a_blender_range():
    assert set(be.PIP_PLATFORMS) == set(be.MARKERS) == {"windows-x64", "macos-arm64", "linux-x64", "linux-arm64"}
    assert be.PYTHONS["3.11"] == ("4.2.0", "5.1.0") and be.PYTHONS["3.13"][0] == "5.1.0"
    assert "numpy" in be.NOT_BUNDLED
