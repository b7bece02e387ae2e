"""The wheel: `pip wheel .` carries every shipped file (configs, schemas, models with their card and
licence, motion data, the Snakefile and rules), nothing of the repository's own; installed into a
throwaway venv it runs a tiny synthetic log to the masks stage from outside the repository.

The wheel is built from a copy of the package's sources (so no build/ or egg-info lands in the
checkout); the default run takes ~25 s. The install-and-run test is slow (~2 min):
`pytest -m slow tests/test_wheel.py`.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from pacerplus.core.paths import (DEFAULT_CONFIG, MODELS_DIR, MOTIONS_DIR, PACKAGE_DIR, PROFILES_DIR, SCHEMA_DIR,
                                  SNAKEFILE, TRAIN_CONFIG_DIR, WORKFLOW_DIR)
from pacerplus.pipeline.registry import declaration

REPO = Path(__file__).resolve().parents[1]
MAX_WHEEL_MB = 40  # the ONNX models are ~20 MB of it


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _package_files(root: Path) -> list[Path]:
    """Every file of the package folder but byte code."""
    return sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc")


def build_wheel(out: Path, pyproject: str | None = None) -> Path:
    """Build the wheel from a copy of pyproject.toml, README.md and pacerplus/ (`pyproject`: other text)."""
    src = out / "src"
    shutil.copytree(PACKAGE_DIR, src / "pacerplus", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    shutil.copy(REPO / "README.md", src / "README.md")
    (src / "pyproject.toml").write_text(pyproject if pyproject is not None else (REPO / "pyproject.toml").read_text())
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--quiet",
                           "-w", str(out / "dist"), str(src)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    wheels = list((out / "dist").glob("pacerplus-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    return build_wheel(tmp_path_factory.mktemp("wheel"))


def missing_data_files(wheel_path: Path) -> list[str]:
    """The package's non-Python files absent from the wheel or different there."""
    with zipfile.ZipFile(wheel_path) as z:
        inside = {n: z.read(n) for n in z.namelist() if n.startswith("pacerplus/") and not n.endswith(".py")}
    bad = []
    for path in _package_files(PACKAGE_DIR):
        if path.suffix == ".py":
            continue
        name = path.relative_to(PACKAGE_DIR.parent).as_posix()
        if name not in inside:
            bad.append(f"{name}: not in the wheel")
        elif _sha(inside[name]) != _sha(path.read_bytes()):
            bad.append(f"{name}: differs in the wheel")
    return bad


def test_every_shipped_file_is_in_the_wheel_with_its_bytes(wheel):
    assert not missing_data_files(wheel)
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
    must = [DEFAULT_CONFIG, TRAIN_CONFIG_DIR / "default.yaml", TRAIN_CONFIG_DIR / "smoke.yaml",
            *(PROFILES_DIR / p / "config.yaml" for p in ("local", "slurm", "kubernetes")),
            SCHEMA_DIR / "config.schema.json", SCHEMA_DIR / "train.schema.json",
            MODELS_DIR / "NOTICE", MODELS_DIR / "blazepose_full.onnx", MODELS_DIR / "blazepose_lite.onnx",
            MODELS_DIR / "policy" / "policy.onnx", MODELS_DIR / "policy" / "MODEL_CARD.md",
            MODELS_DIR / "lifter" / "lifter.onnx", MODELS_DIR / "lifter" / "MODEL_CARD.md",
            MOTIONS_DIR / "NOTICE", MOTIONS_DIR / "humanoid3d_walk.txt", MOTIONS_DIR / "humanoid3d_run.txt",
            SNAKEFILE, WORKFLOW_DIR / "rules" / "common.smk", WORKFLOW_DIR / "rules" / "stages.smk"]
    absent = [p.relative_to(PACKAGE_DIR.parent).as_posix() for p in must
              if p.relative_to(PACKAGE_DIR.parent).as_posix() not in names]
    assert not absent, absent
    # every Python module of the package too (the logger plug-in included)
    modules = {p.relative_to(PACKAGE_DIR.parent).as_posix() for p in _package_files(PACKAGE_DIR) if p.suffix == ".py"}
    assert modules <= names, sorted(modules - names)[:5]
    assert "pacerplus/pipeline/snakemake_plugins/snakemake_logger_plugin_pacerplus/__init__.py" in names


def test_the_wheel_holds_nothing_of_the_repository_and_has_a_sane_size(wheel):
    with zipfile.ZipFile(wheel) as z:
        infos = z.infolist()
        entry_points = z.read(next(n for n in z.namelist() if n.endswith(".dist-info/entry_points.txt"))).decode()
    tops = {i.filename.split("/")[0] for i in infos}
    assert tops == {"pacerplus", wheel.name.split("-py3")[0] + ".dist-info"}, tops  # no tests/, runs/, docs/, ...
    assert not [i.filename for i in infos if "__pycache__" in i.filename or i.filename.endswith(".pyc")]
    assert not [i.filename for i in infos if "/runs/" in i.filename or "/tests/" in i.filename]
    assert "pacerplus = pacerplus.pipeline.cli:main" in entry_points
    assert 5 < wheel.stat().st_size / 1e6 < MAX_WHEEL_MB, wheel.stat().st_size
    onnx = {i.filename: i.file_size for i in infos if i.filename.endswith(".onnx")}
    assert len(onnx) >= 3 and all(size > 100_000 for size in onnx.values()), onnx  # real models, not pointers
    biggest = max(infos, key=lambda i: i.file_size)
    assert biggest.filename.endswith(".onnx"), biggest.filename  # no stray data file outgrows the models


def test_a_data_pattern_left_out_of_pyproject_is_caught(tmp_path):
    """The check fails when pyproject's package-data forgets a kind of file (here the models)."""
    text = (REPO / "pyproject.toml").read_text()
    broken = text.replace('"models/*.onnx", "models/**/*.onnx", ', "")
    assert broken != text, "pyproject.toml's package-data no longer lists the models as this test expects"
    lost = missing_data_files(build_wheel(tmp_path, pyproject=broken))
    assert any("blazepose_full.onnx: not in the wheel" in line for line in lost), lost


def _venv_with_current_deps(root: Path) -> Path:
    """A throwaway venv whose own site-packages come first, then this environment's (the heavy
    dependencies: numpy, torch, mujoco, snakemake, ...). The base interpreter's --system-site-packages
    would not see a venv's packages, so a .pth file names them, written after the install (pip
    then sees no other pacerplus, and this environment's editable finder is never loaded)."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(root)], check=True, timeout=120)
    return root / "bin" / "python"


@pytest.mark.slow
def test_the_installed_wheel_runs_a_tiny_log_to_masks_outside_the_repository(wheel, tmp_path):
    python = _venv_with_current_deps(tmp_path / "venv")
    install = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps",
                              "--no-index", "--quiet", str(wheel)], capture_output=True, text=True, timeout=300)
    assert install.returncode == 0, install.stderr[-3000:]
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    ours = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (Path(purelib) / "zz_current_env.pth").write_text("".join(f"{p}\n" for p in sorted(ours)))
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env.update(MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="osmesa", PATH=f"{python.parent}{os.pathsep}{env['PATH']}")

    def cli(*args: str, timeout: int = 600) -> subprocess.CompletedProcess:
        return subprocess.run([str(python.parent / "pacerplus"), *args], cwd=work, env=env,
                              capture_output=True, text=True, timeout=timeout)

    where = subprocess.run([str(python), "-c", "import pacerplus.core.paths as p; print(p.PACKAGE_DIR)"],
                           cwd=work, env=env, capture_output=True, text=True, check=True).stdout.strip()
    assert Path(where) == Path(purelib) / "pacerplus", where  # the wheel's copy, not the checkout's
    shown = cli("config", "show")
    assert shown.returncode == 0 and shown.stdout == DEFAULT_CONFIG.read_text(), shown.stderr
    synth = cli("synth", "--preset", "tiny", "--seed", "0", "--out", "log")
    assert synth.returncode == 0, synth.stderr[-3000:]
    run = cli("run", "log", "--out", "run", "--until", "masks", "--cores", "2")
    assert run.returncode == 0, run.stderr[-3000:]
    for artefact in declaration("masks").writes:
        found = list((work / "run").glob(artefact.pattern().replace("{segment}", "*").replace("{pedestrian}", "*")))
        assert found and all(p.stat().st_size > 0 for p in found), artefact.pattern()
    assert not list((work / "run").glob("*/simulate"))  # it stopped at masks
    log = (work / "run" / "logs" / "snakemake.log").read_text()
    assert f"Snakefile: {Path(where) / SNAKEFILE.relative_to(PACKAGE_DIR)}\n" in log  # the installed Snakefile ran
