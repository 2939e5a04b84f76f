"""No bad input that hurts (issue #17): every command fuzzed, and the findings of the
402-case fuzz run as explicit cases.

Every case runs the CLI in process (``gpnet.cli.main.main``) and checks the rules of
:mod:`gpnet.io.outputs` and :mod:`gpnet.cli.main`: exit code 0 or 1 (130 for Ctrl-C), never
a traceback, at most one ``error:`` line (exactly one for a refused command line), nothing
left behind by a failure, no existing path of another kind replaced, files and folders made
with the umask's permissions.

Cheap by design: tiny inputs made once per module, and every refused command line fails
before any heavy work (the output check comes after every setting is checked, before any
work, so an existing path of the wrong kind at ``--out`` is a "late poison" that ends any
otherwise valid fuzzed command line in milliseconds).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import os
import re
import signal
import stat
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gpnet.cli.main import main
from gpnet.grasp import Grasps, write_gpnet_text, write_grasp_sets

UMASK = 0o027
FILE_MODE, DIR_MODE = 0o666 & ~UMASK, 0o777 & ~UMASK
#: Hypothesis settings: 12 fixed examples per property (fast and repeatable);
#: GPNET_FUZZ_EXAMPLES=500 draws that many fresh random ones (a deeper, slower hunt).
_EXAMPLES = int(os.environ.get("GPNET_FUZZ_EXAMPLES", "0") or 0)
FUZZ = settings(max_examples=_EXAMPLES or 12, deadline=None, derandomize=not _EXAMPLES, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


# ------------------------------------------------------------------ running the CLI
class Hung(BaseException):
    """A command ran past its time (e.g. blocked opening a FIFO): a failure, not a hang."""


@dataclasses.dataclass
class Run:
    args: list
    code: int
    out: str
    err: str

    @property
    def errors(self) -> list[str]:
        return [line for line in self.err.splitlines() if line.startswith("error:")]

    def __str__(self) -> str:
        return f"gpnet {' '.join(self.args)} -> {self.code}\n{self.err[-3000:]}"


def gpnet(*args, timeout: int = 60) -> Run:
    """``main(args)`` with its output captured; :class:`Hung` after ``timeout`` s."""
    args = [str(a) for a in args]

    def alarm(signum, frame):
        raise Hung(f"gpnet {' '.join(args)} ran past {timeout} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(timeout)
    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(args)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    return Run(args, code, out.getvalue(), err.getvalue())


def snapshot(root: Path) -> dict:
    """Every path under ``root`` (links not followed): kind, and size + mtime of files."""
    entries = {}
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            path = os.path.join(folder, name)
            st_ = os.lstat(path)
            regular = stat.S_ISREG(st_.st_mode)
            entries[os.path.relpath(path, root)] = (stat.S_IFMT(st_.st_mode), st_.st_size if regular else 0,
                                                    st_.st_mtime_ns if regular else 0)
    return entries


def assert_clean(run: Run) -> None:
    """Exit 0 or 1, no traceback, at most one error line."""
    assert run.code in (0, 1), str(run)
    assert "Traceback" not in run.err and "Traceback" not in run.out, str(run)
    assert len(run.errors) <= 1, str(run)


def assert_refused(run: Run, root: Path, before: dict, match: str | None = None) -> None:
    """Exit 1 with exactly one error line (matching ``match``) and ``root`` as it was."""
    assert_clean(run)
    assert run.code == 1 and len(run.errors) == 1, str(run)
    if match is not None:
        assert re.search(match, run.errors[0]), str(run)
    assert snapshot(root) == before, f"{run}\nchanged: {_diff(before, snapshot(root))}"


def _diff(a: dict, b: dict) -> dict:
    return {k: (a.get(k), b.get(k)) for k in set(a) | set(b) if a.get(k) != b.get(k)}


def assert_umask_modes(*paths: Path) -> None:
    """Every file (folder) at or under ``paths`` has mode 0666 (0777) less the umask."""
    for top in paths:
        for path in [top, *(top.rglob("*") if top.is_dir() else [])]:
            mode = stat.S_IMODE(os.lstat(path).st_mode)
            assert mode == (DIR_MODE if path.is_dir() else FILE_MODE), f"{path}: {oct(mode)}"


# ------------------------------------------------------------------ the workspace (made once)
@dataclasses.dataclass
class Workspace:
    root: Path
    meshes: Path
    obj: Path
    gt: Path
    pred: Path
    ds: Path
    acronym: Path
    ckpt: Path
    bad: Path
    cloud: Path
    depth: Path
    pose: Path


def _box_grasps() -> Grasps:
    contacts = np.array([[-0.02, y, 0.03] for y in np.linspace(-0.02, 0.02, 3)])
    return Grasps.from_contacts(contacts, contacts * [-1, 1, 1], np.full(3, np.pi / 2))


@pytest.fixture(scope="module")
def ws(tmp_path_factory, tiny_checkpoint):
    mask = os.umask(UMASK)
    root = tmp_path_factory.mktemp("fuzz")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("GPNET_CACHE_DIR", str(root.parent / f"{root.name}-cache"))
        patch.delenv("GPNET_DEBUG", raising=False)
        (root / "cwd").mkdir()
        patch.chdir(root / "cwd")  # relative paths drawn by the fuzzer land in the workspace
        meshes = root / "meshes"
        meshes.mkdir()
        box = trimesh.creation.box((0.04, 0.06, 0.05))
        box.apply_translation((0, 0, 0.025))
        box.export(meshes / "a.obj")
        assert gpnet("objects", "synth", "--category", "box", "--count", "1", "--out", root / "objs").code == 0
        grasps = _box_grasps()
        write_grasp_sets(root / "gt.h5", {"a": grasps}, {"a": {"success": np.array([1.0, 0, 0])}})
        write_gpnet_text(root / "pred.txt", {"a": grasps})
        ds = root / "ds"
        run = gpnet("generate", "--objects", meshes, "--out", ds, "--scenes", "1", "--views", "1", "--pairs", "5",
                    "--pitches", "1")
        assert run.code == 0, str(run)
        assert gpnet("dataset", "export", ds, "--out", root / "acronym").code == 0
        bad = root / "bad"
        bad.mkdir()
        np.save(bad / "strings.npy", np.array([["a", "b", "c"]] * 300))
        np.save(bad / "transposed.npy", np.random.default_rng(0).uniform(0, 0.05, (3, 500)))
        np.save(bad / "flat.npy", np.zeros(30))
        np.save(bad / "nan.npy", np.full((400, 3), np.nan))
        np.save(bad / "empty.npy", np.zeros((0, 3)))
        np.save(bad / "cube.npy", np.zeros((4, 4, 4)))
        (bad / "garbage.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
        (bad / "garbage.npy").write_bytes(b"\x93NUMPY garbage")
        (bad / "garbage.obj").write_bytes(b"\x00\xff garbage \x13")
        (bad / "garbage.h5").write_bytes(b"not hdf5 at all")
        (bad / "garbage.pt").write_bytes(b"not a checkpoint")
        (bad / "garbage.txt").write_text("this is not\na grasp file, at all,\n")
        (bad / "empty.txt").write_text("")
        (bad / "numbers.txt").write_text("a\n0 0 0 1 0 0 0\n")
        (bad / "binary.json").write_bytes(b"\xff\xfe\x00garbage")
        (bad / "null-sampling.json").write_text('{"sampling": null}')
        (bad / "list.json").write_text("[1, 2]")
        (bad / "huge-pairs.json").write_text('{"sampling": {"n_pairs": 1000000000000}}')
        (bad / "float-pairs.json").write_text('{"sampling": {"n_pairs": 1e12}}')
        (bad / "huge-sample.json").write_text('{"n_pairs": 1000000000000}')
        (bad / "pose3.json").write_text("[[1, 0, 0], [0, 1, 0], [0, 0, 1]]")
        (bad / "empty-folder").mkdir()
        os.mkfifo(bad / "fifo.txt")
        cloud = root / "cloud.npy"
        np.save(cloud, np.random.default_rng(0).uniform((-0.02, -0.03, 0.001), (0.02, 0.03, 0.05), (600, 3)))
        np.save(root / "depth.npy", np.full((24, 32), 0.5, dtype=np.float32))
        (root / "pose.json").write_text(json.dumps(np.eye(4).tolist()))
        yield Workspace(root=root, meshes=meshes, obj=root / "objs" / "box-s0-000", gt=root / "gt.h5",
                        pred=root / "pred.txt", ds=ds, acronym=root / "acronym" / "a.h5", ckpt=tiny_checkpoint,
                        bad=bad, cloud=cloud, depth=root / "depth.npy", pose=root / "pose.json")
    os.umask(mask)


# ------------------------------------------------------------------ valid, cheap command lines
#: Commands writing a file, with the output suffix they need.
FILE_OUTPUTS = {"sample": ".h5", "simulate": ".csv", "dataset import": ".h5", "predict": ".txt", "view": ".png",
                "benchmark-planners --save-predictions": ".h5"}
#: Commands writing a folder.
FOLDER_OUTPUTS = ["objects prepare", "objects synth", "objects import-pybullet", "render", "generate",
                  "dataset export", "train", "evaluate", "benchmark-planners", "demo"]


def command_line(ws: Workspace, command: str, out: Path) -> list:
    """A valid and cheap command line of ``command`` writing ``out``."""
    small = ["--threads", "1"]
    lines = {
        "objects prepare": ["objects", "prepare", ws.meshes / "a.obj", "--decomposition", "none", "--out", out],
        "objects synth": ["objects", "synth", "--category", "box", "--count", "1", "--out", out],
        "objects import-pybullet": ["objects", "import-pybullet", "--count", "1", "--decomposition", "none",
                                    "--out", out],
        "sample": ["sample", ws.obj, "--pairs", "20", "--pitches", "2", "--out", out],
        "simulate": ["simulate", ws.pred, "--objects", ws.meshes, "--out", out],
        "render": ["render", ws.obj, "--views", "1", "--width", "32", "--height", "24", "--out", out],
        "generate": ["generate", "--objects", ws.meshes, "--scenes", "1", "--views", "1", "--pairs", "5",
                     "--pitches", "1", "--out", out],
        "dataset export": ["dataset", "export", ws.ds, "--out", out],
        "dataset import": ["dataset", "import", ws.acronym, "--out", out],
        "train": ["train", "--data", "synthetic:2:1", "--model", "tiny", "--epochs", "1", "--proposals", "16",
                  "--grasps", "16", *small, "--out", out],
        "predict": ["predict", "--data", ws.ds, "--object-id", "a", "--checkpoint", ws.ckpt, *small, "--out", out],
        "evaluate": ["evaluate", "--predictions", ws.pred, "--objects", ws.meshes, "--ground-truth", ws.gt,
                     "--out", out],
        "benchmark-planners": ["benchmark-planners", "--objects", ws.meshes, "--planner", "random", "--n-grasps", "10",
                               "--out", out],
        "benchmark-planners --save-predictions": ["benchmark-planners", "--objects", ws.meshes, "--planner", "random",
                                                  "--n-grasps", "10", "--save-predictions", out],
        "view": ["view", "--grasps", ws.pred, "--mesh", ws.meshes / "a.obj", "--png", out],
        "demo": ["demo", "--checkpoint", ws.ckpt, "--count", "1", "--object-id", "box-s0-000", "--width", "160",
                 "--height", "120", "--sim-grasps", "0", "--no-png", *small, "--out", out],
    }
    return lines[command]


def written_path(command: str, out: Path) -> Path:
    """Where ``command`` writes when given ``out`` (the benchmark adds the planner's name)."""
    return out.with_name(f"{out.stem}_random{out.suffix}") if command.endswith("--save-predictions") else out


# ------------------------------------------------------------------ paths of every other kind at --out
KIND_MESSAGE = {
    "folder": r"is a folder, not a file; refusing to replace it",
    "empty folder": r"is a folder, not a file; refusing to replace it",
    "file": r"is a file, not a folder; refusing to replace it",
    "non-empty folder": r"is a non-empty folder that is not .*pass --overwrite to replace it",
    "fifo": r"is a device, pipe or other special file",
    "device": r"is a device, pipe or other special file",
    "link to /dev/null": r"is a device, pipe or other special file",
    "broken link": r"is a device, pipe or other special file \(or a broken link\)",
    "under a file": r"is not a folder, so nothing can be written under it",
}
FILE_KINDS = ["folder", "empty folder", "fifo", "device", "link to /dev/null", "broken link", "under a file"]
FOLDER_KINDS = ["file", "non-empty folder", "fifo", "device", "link to /dev/null", "broken link", "under a file"]


def make_kind(path: Path, kind: str) -> Path:
    """Put a ``kind`` at ``path`` (a /dev/null-like device needs root: skipped otherwise)."""
    if kind == "file":
        path.write_text("keep\n")
    elif kind in ("folder", "non-empty folder"):
        path.mkdir()
        (path / "notes.txt").write_text("mine\n")
    elif kind == "empty folder":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "device":
        try:
            os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, 3))
        except (PermissionError, OSError):
            pytest.skip("creating a character device needs root")
    elif kind == "link to /dev/null":
        path.symlink_to("/dev/null")
    elif kind == "broken link":
        path.symlink_to(path.parent / "missing-target")
    elif kind == "under a file":
        (path.parent / "afile").write_text("keep\n")
        return path.parent / "afile" / path.name
    return path


@pytest.mark.parametrize("command, kind", [(c, k) for c in FILE_OUTPUTS for k in FILE_KINDS]
                         + [(c, k) for c in FOLDER_OUTPUTS for k in FOLDER_KINDS])
def test_no_output_replaces_a_path_of_another_kind(ws, tmp_path, command, kind):
    """--out naming a file for a folder (and the reverse), a FIFO, a device, a link to
    /dev/null, a broken link, a non-empty foreign folder or a path under a file: refused in
    one line, and everything (the path included) as it was."""
    name = "out" + FILE_OUTPUTS.get(command, "")
    target = make_kind(written_path(command, tmp_path / name), kind)
    out = target.with_name(name) if command.endswith("--save-predictions") else target
    before = snapshot(tmp_path)
    assert_refused(gpnet(*command_line(ws, command, out)), tmp_path, before, KIND_MESSAGE[kind])


@pytest.mark.parametrize("command", [*FILE_OUTPUTS, *[c for c in FOLDER_OUTPUTS if c != "demo"]])
def test_outputs_are_made_with_the_umask(ws, tmp_path, command):
    """A successful run writes exactly its output, every file 0666 and every folder 0777 less
    the umask (0027 here: 0640 / 0750), not mkstemp's 0600 / mkdtemp's 0700."""
    out = tmp_path / ("out" + FILE_OUTPUTS.get(command, ""))
    run = gpnet(*command_line(ws, command, out))
    assert_clean(run)
    assert run.code == 0 and not run.errors, str(run)
    written = written_path(command, out)
    assert written.is_file() if command in FILE_OUTPUTS else written.is_dir()
    extra = {"sample": [out.with_name(out.name + ".config.json")]}.get(command, [])
    assert sorted(tmp_path.iterdir()) == sorted([written, *extra])  # nothing else, no temporaries
    assert_umask_modes(written, *extra)
    assert not [p for p in written.rglob("*") if ".tmp" in p.name] if written.is_dir() else True


@pytest.mark.slow
def test_demo_output_is_made_with_the_umask(ws, tmp_path):
    out = tmp_path / "demo"
    run = gpnet(*command_line(ws, "demo", out))
    assert run.code == 0, str(run)
    assert_umask_modes(out)


# ------------------------------------------------------------------ poisoned command lines
@dataclasses.dataclass(frozen=True)
class P:
    """A poison: ``args`` appended to a valid command line (a repeated option overrides the
    valid one), after replacing the token ``swap[0]`` by ``swap[1]``.  ``{name}`` in a token
    is a workspace path (``{missing}``: a path that does not exist)."""

    args: tuple = ()
    swap: tuple | None = None
    match: str | None = None

    def __str__(self) -> str:
        swap = f"{self.swap[0]}->{self.swap[1]} " if self.swap else ""
        return (swap + " ".join(self.args)).replace("{", "").replace("}", "") or "none"


def p(*args, swap=None, match=None) -> P:
    return P(tuple(args), swap, match)


def resolve(ws: Workspace, token) -> str:
    names = {"bad": ws.bad, "meshes": ws.meshes, "obj": ws.obj, "ds": ws.ds, "pred": ws.pred, "gt": ws.gt,
             "ckpt": ws.ckpt, "acronym": ws.acronym, "cloud": ws.cloud, "depth": ws.depth, "pose": ws.pose,
             "missing": ws.root / "missing"}
    return str(token).format(**names) if isinstance(token, str) else str(token)


def poisoned(ws: Workspace, command: str, out: Path, poison: P) -> list[str]:
    line = [str(t) for t in BASES.get(command, command_line)(ws, command, out)]
    if poison.swap is not None:
        old, new = resolve(ws, poison.swap[0]), resolve(ws, poison.swap[1])
        line[line.index(old)] = new
    return line + [resolve(ws, a) for a in poison.args]


def _cloud_line(ws, command, out):
    return ["predict", "--cloud", ws.cloud, "--checkpoint", ws.ckpt, "--threads", "1", "--out", out]


def _depth_line(ws, command, out):
    return ["predict", "--depth", ws.depth, "--intrinsics", "30,30,16,12", "--camera-pose", ws.pose,
            "--checkpoint", ws.ckpt, "--threads", "1", "--out", out]


def _evaluate_data_line(ws, command, out):
    return ["evaluate", "--predictions", ws.pred, "--data", ws.ds, "--out", out]


def _info_line(ws, command, out):
    return {"dataset info": ["dataset", "info", ws.ds], "objects info": ["objects", "info", ws.obj]}[command]


BASES = {"predict --cloud": _cloud_line, "predict --depth": _depth_line, "evaluate --data": _evaluate_data_line,
         "dataset info": _info_line, "objects info": _info_line}
SUFFIX = {**FILE_OUTPUTS, "predict --cloud": ".txt", "predict --depth": ".txt"}

SEED = r"Invalid value for '--seed': Input should be greater than or equal to 0"
SPECIAL = r"is a device, pipe or other special file"
POISONS = {
    "objects prepare": [
        p(swap=("{meshes}/a.obj", "{missing}.obj")), p(swap=("{meshes}/a.obj", "{bad}/empty-folder"), match="no mesh files"),
        p("--density", "nan", match="density must be > 0, got nan"), p("--density", "-1"), p("--density", "0"),
        p("--density", "inf"), p("--friction", "-1", match="friction must be >= 0"), p("--decomposition", "bogus"),
        p("--scale-policy", "bogus"), p("--jobs", "0", match="Invalid value for '--jobs'"),
        p("--bogus", match="No such option: --bogus"), p("--out", match="requires an argument|Option '--out'")],
    "objects synth": [
        p("--category", "teapot", match="unknown category 'teapot'"), p("--count", "-1"),
        p("--count", "x", match="'--count' / '-n': Input should be a valid integer"),
        p("--count", "1000000000", match=r"--count 1,000,000,000 would take ~3,472 days .* the limit is 10,000 "
                                          r"objects per category"),
        p("--seed", "-1", match=SEED), p("--density", "nan"), p("--friction", "-1")],
    "objects import-pybullet": [
        p("--set", "bogus", match="unknown set 'bogus'"), p("--count", "-1"), p("--decomposition", "bogus"),
        p("--density", "0"), p("--jobs", "0")],
    "objects info": [p(swap=("{obj}", "{missing}")), p(swap=("{obj}", "{meshes}"), match="not a prepared object"),
                     p(swap=("{obj}", "{pred}"))],
    "sample": [
        p("--pairs", "0", match="n_pairs must be a positive integer, got 0"), p("--pairs", "-1"),
        p("--pairs", "10000000", match=r"n_pairs=10,000,000 x pitches=2 = 20,000,000 candidates would need "
                                       r"~10.4 GB of memory and ~1.1 hours .*; the limit is 4,000,000 candidates"),
        p("--pitches", "0"), p("--pitches", "65", match="the limit is 4,000,000 candidates"),
        p("--seed", "-1", match=SEED), p("--friction", "nan", match="friction must be >= 0, got nan"),
        p("--friction", "-1"), p("--gripper", "nope", match="unknown gripper 'nope'"), p("--solid", "cubes"),
        p("--config", "{missing}.json", match="cannot read config"), p("--config", "{bad}/binary.json", match="cannot read config"),
        p("--config", "{bad}/list.json", match="expected a mapping"),
        p("--config", "{bad}/huge-sample.json", match="1,000,000,000,000 x pitches=8 .* the limit is"),
        p(swap=("{obj}", "{missing}"), match="not a folder"), p(swap=("{obj}", "{meshes}"), match="not a prepared object"),
        p("--out", "x.csv", match="output must be .h5")],
    "simulate": [
        p(swap=("{pred}", "{missing}.txt"), match="no such file"), p(swap=("{pred}", "{bad}/empty.txt")),
        p(swap=("{pred}", "{bad}/fifo.txt"), match=SPECIAL), p(swap=("{pred}", "{bad}/garbage.txt")),
        p(swap=("{pred}", "{bad}/numbers.txt"), match="got blank-separated ones"),
        p(swap=("{pred}", "{bad}/strings.npy"), match="unknown grasp file extension"),
        p("--objects", "{missing}", match="not a folder"), p("--objects", "{pred}"), p("--protocol", "bogus"),
        p("--engine", "bogus"), p("--engine", "mujoco", match="does not run the gpnet protocol"), p("--jobs", "0"),
        p("--top-k-rule", "floor"), p("--protocol", "seed", "--scene-seed", "-1", match="'--scene-seed'"),
        p("--out", "x.json", match="unknown table extension")],
    "render": [
        p(swap=("{obj}", "{missing}"), match="is not a folder"), p(swap=("{obj}", "{meshes}")), p(swap=("{obj}", "{pred}")),
        p("--views", "0", match="'--views'"),
        p("--views", "1000000", match=r"1,000,000 views of 32 x 24 would need ~8.4 GB of memory and ~5.6 hours; "
                                      r"the limit is 10,000 views and 4.0 GB of images"),
        p("--width", "100000", "--height", "100000",
          match=r"100,000 x 100,000 = 10,000,000,000 pixels would need ~1,000.0 GB of memory and ~58 minutes per "
                r"view; the limit is 16,777,216 pixels \(e.g. 4096 x 4096\) and 8,192 per side"),
        p("--width", "0"), p("--fov", "nan", match="fov_y_deg must be > 0, got nan"), p("--fov", "180"),
        p("--seed", "-1", match=SEED), p("--depth-format", "exr"), p("--pose", "bogus")],
    "generate": [
        p("--objects", "{missing}", match="no such file or folder"),
        p(swap=("{meshes}", "{bad}/empty-folder"), match="no mesh files"), p("--scenes", "0"),
        p("--scenes", "101", match="scenes_per_object must be <= 100"), p("--views", "0"),
        p("--views", "1000000", match=r"1,000,000 views of 320 x 240 would need ~844.8 GB"),
        p("--pairs", "0"), p("--pairs", "10000000", match="10,000,000 candidates would need ~5.2 GB"),
        p("--pitches", "65"), p("--protocol", "bogus"), p("--engine", "mujoco", "--protocol", "gpnet"),
        p("--seed", "-1", match="seed must be an integer >= 0, got -1"), p("--jobs", "0"), p("--backend", "bogus"),
        p("--preset", "bogus", match="unknown preset"), p("--bundled-count", "0"),
        p("--config", "{bad}/null-sampling.json",
          match=r"^error: cannot use config: GenerateConfig: sampling must be a mapping of SamplingConfig settings, "
                r"got null$"),
        p("--config", "{bad}/huge-pairs.json", match="1,000,000,000,000 x pitches=8 = 8,000,000,000,000 candidates would need ~4,160,000.0 GB"),
        p("--config", "{bad}/float-pairs.json", match="n_pairs must be a positive integer, got 1000000000000.0"),
        p("--config", "{bad}/binary.json", match="cannot use config"), p("--config", "{bad}/list.json"),
        p("--config", "{missing}.json")],
    "dataset info": [p(swap=("{ds}", "{missing}")), p(swap=("{ds}", "{meshes}"), match="not a gpnet dataset"),
                     p(swap=("{ds}", "{pred}"))],
    "dataset export": [p(swap=("{ds}", "{missing}"), match="not a gpnet dataset"), p(swap=("{ds}", "{meshes}")),
                       p("--format", "bogus", match="unknown format 'bogus'")],
    "dataset import": [p(swap=("{acronym}", "{missing}.h5")), p(swap=("{acronym}", "{bad}/garbage.h5")),
                       p(swap=("{acronym}", "{pred}")), p("--format", "bogus"), p("--format", "gpnet"),
                       p("--out", "x.json", match="unknown grasp file extension")],
    "train": [
        p("--data", "{missing}"), p("--data", "synthetic:0"), p("--data", "synthetic:x"),
        p("--data", "synthetic:100000000", match=r"200,000,000 synthetic views would need ~20,000.0 GB of memory"),
        p("--data", "{meshes}"), p("--epochs", "0"), p("--device", "gpu0", match="expected cpu, cuda or cuda:N"),
        p("--seed", "-1", match=SEED), p("--model", "huge"), p("--lr", "nan", match="lr must be > 0, got nan"),
        p("--lr", "0"), p("--weight-decay", "-1"), p("--proposals", "0"), p("--grasps", "0"),
        p("--val-fraction", "1.5"), p("--checkpoint-every", "0"), p("--threads", "-1"), p("--init", "{missing}.pt"),
        p("--init", "{bad}/garbage.pt"), p("--resume", match="holds no run to resume"),
        p("--resume", "--overwrite", match="give one of them"),
        p("--model", "graspnet6dof", "--resume", match="holds no run to resume"),
        p("--model", "graspnet6dof", "--init", "{ckpt}", match="a GPNet checkpoint, not a 6-DOF-GraspNet-style")],
    "predict": [
        p("--object-id", "nope", match="no object 'nope'"), p("--view", "-1"), p("--view", "5", match="has 1 views"),
        p("--checkpoint", "{missing}.pt"), p("--checkpoint", "{bad}/garbage.pt"), p("--device", "gpu0"),
        p("--score-threshold", "2"), p("--approach", "-1"), p("--pitch-samples", "65"), p("--max-grasps", "-1"),
        p("--camera-position", "1,2,3", match="is for --cloud only"), p("--split", "train"),
        p("--cloud", "{cloud}", match="pass exactly one of"), p("--data", "{meshes}"),
        p("--out", "x.json", match="use a .h5 or .txt file name")],
    "predict --cloud": [
        p(swap=("{cloud}", "{bad}/strings.npy"), match=r"expected numbers, got an array of text \(<U1\)"),
        p(swap=("{cloud}", "{bad}/transposed.npy"), match=r"got shape \(3, 500\), which looks transposed"),
        p(swap=("{cloud}", "{bad}/flat.npy")), p(swap=("{cloud}", "{bad}/nan.npy"), match="non-finite"),
        p(swap=("{cloud}", "{bad}/empty.npy"), match="no points"), p(swap=("{cloud}", "{bad}/cube.npy")),
        p(swap=("{cloud}", "{bad}/garbage.npy"), match="unreadable point cloud"),
        p(swap=("{cloud}", "{missing}.npy"), match="no such point-cloud file"),
        p(swap=("{cloud}", "{bad}/garbage.txt")), p(swap=("{cloud}", "{bad}/garbage.png"), match="unknown point-cloud format"),
        p("--camera-position", "1,2", match="expected 3 comma-separated numbers")],
    "predict --depth": [
        p(swap=("{depth}", "{bad}/garbage.png"), match=r"not a readable PNG depth image \(UnidentifiedImageError"),
        p(swap=("{depth}", "{bad}/strings.npy"), match=r"expected one \(H, W\) channel of numbers"),
        p(swap=("{depth}", "{bad}/cube.npy")), p(swap=("{depth}", "{bad}/garbage.npy")),
        p(swap=("{depth}", "{missing}.npy"), match="no such file"), p(swap=("{depth}", "{bad}/garbage.txt")),
        p("--intrinsics", "1,2,3", match="expected 4 comma-separated numbers"), p("--intrinsics", "a,b,c,d"),
        p(swap=("{pose}", "{bad}/pose3.json"), match="expected a finite 4x4 matrix"),
        p(swap=("{pose}", "{missing}.json")), p(swap=("{pose}", "{bad}/garbage.png"))],
    "evaluate": [
        p(swap=("{pred}", "{missing}.txt")), p(swap=("{pred}", "{bad}/empty.txt"), match="empty predictions file"),
        p(swap=("{pred}", "{bad}/fifo.txt"), match=SPECIAL), p(swap=("{pred}", "{bad}/numbers.txt")),
        p(swap=("{pred}", "{bad}/garbage.txt")), p("--objects", "{missing}"), p("--ground-truth", "{missing}.h5"),
        p("--ground-truth", "{bad}/garbage.h5"), p("--split", "bogus", match="--split chooses objects of a --data"),
        p("--data", "{ds}", match="give exactly one of"), p("--centre-threshold", "nan"), p("--angle-threshold", "0"),
        p("--top-k", "0"), p("--top-k", "150"), p("--top-k-rule", "floor"), p("--sim", "--max-sim-grasps", "-1"),
        p("--sim", "--protocol", "seed", match="needs --data"), p("--sim", "--engine", "bogus")],
    "evaluate --data": [
        p("--split", "bogus", match=r"^error: unknown split 'bogus': a dataset's splits are train and test$"),
        p("--split", "val"), p("--data", "{meshes}")],
    "benchmark-planners": [
        p("--objects", "{missing}"), p("--objects", "{pred}"), p("--ground-truth", "{missing}.h5"),
        p("--observations", "{missing}.npz"), p("--observations", "{bad}/garbage.png"), p("--views", "0"),
        p("--views", "1000000", match="1,000,000 views of 640 x 480 would need"), p("--planner", "bogus"),
        p("--n-grasps", "0"), p("--n-grasps", "1000000000", match=r"n_grasps must be an integer in 1..200,000"),
        p("--planner", "gpnet", "--checkpoint", "{bad}/garbage.pt"), p("--seed", "-1"), p("--engine", "bogus"),
        p("--max-sim-grasps", "-1"), p("--planner", "graspnet6dof", "--graspnet6dof-checkpoint", "{missing}.pt", match="no such checkpoint file"),
        p("--planner", "graspnet6dof", "--graspnet6dof-checkpoint", "{bad}/garbage.pt"),
        p("--table1", "--graspnet6dof-checkpoint", "{ckpt}", match="a GPNet checkpoint, not a 6-DOF-GraspNet-style")],
    "view": [
        p(swap=("{pred}", "{missing}.txt")), p(swap=("{pred}", "{bad}/empty.txt")),
        p(swap=("{pred}", "{bad}/fifo.txt"), match=SPECIAL), p(swap=("{pred}", "{bad}/garbage.txt")),
        p("--object", "nope", match="no object 'nope'"), p("--mesh", "{missing}.obj"), p("--mesh", "{bad}/garbage.obj"),
        p("--objects", "{meshes}", match="not both"), p("--points", "{bad}/strings.npy"),
        p("--points", "{bad}/transposed.npy", match="looks transposed"), p("--colour-by", "size"),
        p("--colour-by", "outcome", match="no 'outcome' quality"), p("--max-grasps", "-1"),
        p("--serve", "--port", "70000", match="'--port'")],
    "demo": [
        p("--object-id", "teapot", match="is not among the 1 bundled objects"), p("--count", "0"),
        p("--count", "1000000000", match="would take ~3,472 days"), p("--view", "-1"),
        p("--view", "1000000000", match=r"--view must be in 0..9999"), p("--seed", "-1", match=SEED),
        p("--width", "8"), p("--height", "100000"), p("--sim-grasps", "-1"), p("--engine", "bogus"),
        p("--max-grasps", "-1"), p("--score-threshold", "nan", match="score_threshold must be in"),
        p("--device", "gpu0"), p("--threads", "-1"), p("--checkpoint", "{missing}.pt"),
        p("--checkpoint", "{bad}/garbage.pt")],
}


@pytest.mark.parametrize("command, poison", [(c, x) for c, xs in POISONS.items() for x in xs], ids=str)
def test_a_bad_command_line_fails_in_one_line_and_leaves_nothing(ws, tmp_path, command, poison):
    """Each poison (a bad value, a bad or missing input, a huge request, a wrong choice) is
    refused with exit code 1 and one `error:` line; the workspace and the output's folder are
    as they were."""
    out = tmp_path / ("out" + SUFFIX.get(command, ""))
    line = poisoned(ws, command, out, poison)
    before, before_ws = snapshot(tmp_path), snapshot(ws.root)
    assert_refused(gpnet(*line), tmp_path, before, poison.match)
    assert snapshot(ws.root) == before_ws


# ------------------------------------------------------------------ fuzzed option values (hypothesis)
#: Options taking a value, per command (outputs, caches and --threads, which sets torch's
#: global thread count, left out).
OPTIONS = {
    "objects prepare": ["--density", "--friction", "--decomposition", "--scale-policy", "--jobs"],
    "objects synth": ["--category", "--count", "--seed", "--density", "--friction"],
    "objects import-pybullet": ["--set", "--count", "--density", "--friction", "--decomposition", "--jobs"],
    "sample": ["--pairs", "--pitches", "--seed", "--friction", "--gripper", "--config", "--solid"],
    "simulate": ["--objects", "--protocol", "--engine", "--jobs", "--gripper", "--scene-seed", "--top-k-rule"],
    "render": ["--views", "--width", "--height", "--fov", "--seed", "--depth-format", "--pose"],
    "generate": ["--objects", "--preset", "--config", "--scenes", "--views", "--pairs", "--pitches", "--protocol",
                 "--engine", "--seed", "--jobs", "--backend", "--ray-address", "--bundled-count"],
    "dataset export": ["--format"],
    "dataset import": ["--format"],
    "train": ["--data", "--epochs", "--device", "--seed", "--model", "--lr", "--weight-decay", "--proposals",
              "--grasps", "--val-fraction", "--checkpoint-every", "--init", "--offset-weight", "--decoded-grasps",
              "--angle-weight"],
    "predict": ["--object-id", "--view", "--seed", "--width", "--height", "--checkpoint", "--split",
                "--score-threshold", "--approach", "--friction-cone", "--friction-cone-tolerance", "--pitch-samples",
                "--max-occluded",
                "--max-grasps", "--device"],
    "predict --cloud": ["--camera-position", "--checkpoint", "--approach", "--score-threshold", "--max-grasps"],
    "predict --depth": ["--intrinsics", "--camera-pose", "--checkpoint", "--friction-cone"],
    "evaluate": ["--predictions", "--ground-truth", "--split", "--protocol", "--engine", "--centre-threshold",
                 "--angle-threshold", "--top-k", "--top-k-rule", "--max-sim-grasps"],
    "benchmark-planners": ["--ground-truth", "--observations", "--views", "--planner", "--n-grasps", "--checkpoint",
                           "--seed", "--engine", "--max-sim-grasps", "--graspnet6dof-checkpoint"],
    "view": ["--grasps", "--object", "--mesh", "--points", "--colour-by", "--max-grasps", "--host", "--port"],
    "demo": ["--object-id", "--count", "--checkpoint", "--view", "--seed", "--width", "--height", "--sim-grasps",
             "--engine", "--max-grasps", "--score-threshold", "--device"],
}
VALUES = st.one_of(
    st.integers(min_value=-10**15, max_value=10**15).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=12),
    st.sampled_from(["", "nan", "-inf", "1e400", "0x1F", "１２", "-0", "1,2,3", "..", "/dev/null", "synthetic:3",
                     "synthetic:2:1:-1", "gpnet", "seed", "mujoco", "cuda", "all", "train", " 7 "]),
)


@pytest.fixture(scope="module")
def late(ws):
    """Outputs of the wrong kind (a file for a folder, a folder for a file), made once:
    the check every otherwise valid command line ends on, before any work."""
    folder = ws.root / "late"
    folder.mkdir()
    (folder / "file").write_text("keep\n")
    for suffix in set(SUFFIX.values()):
        (folder / f"folder{suffix}").mkdir()
        (folder / f"folder{suffix}" / "notes.txt").write_text("mine\n")
    return folder


@pytest.mark.parametrize("command", list(OPTIONS))
@FUZZ
@given(data=st.data())
def test_fuzzed_option_values_fail_in_one_line(ws, late, command, data):
    """Any values of any options, with --out naming a path of the wrong kind: exit 1 with
    exactly one error line, fast, and the workspace untouched (a bad value is reported by
    its own check, a good one ends at the output check)."""
    chosen = data.draw(st.lists(st.sampled_from(OPTIONS[command]), min_size=1, max_size=3, unique=True))
    extra = [token for flag in chosen for token in (flag, data.draw(VALUES, label=flag))]
    out = late / (f"folder{SUFFIX[command]}" if command in SUFFIX else "file")
    base = BASES.get(command, command_line)(ws, command, out)
    if command == "benchmark-planners":  # its file output, so the folder check ends it
        base = base[:-2] + ["--out", late / "file"]
    before = snapshot(ws.root)
    run = gpnet(*base, *extra, timeout=30)
    assert_refused(run, ws.root, before)


@FUZZ
@given(text=st.text(max_size=200) | st.lists(st.sampled_from(
    ["\ufeff", "a", "my mug", " b ", "#c", "0,0,0,1,0,0,0", "1,2,3", "0 0 0 1 0 0 0", "x,y", ",", "nan,0,0,1,0,0,0",
     "0,0,0,0,0,0,0", "\n", "\r\n", "\t"]), max_size=12).map("\n".join))
def test_fuzzed_grasp_text_parses_or_names_the_line(text):
    from gpnet.errors import FileFormatError
    from gpnet.grasp.formats import parse_gpnet_text

    try:
        blocks = parse_gpnet_text(text, "f.txt")
    except FileFormatError as exc:
        assert str(exc).startswith("f.txt") and "\n" not in str(exc)
    else:
        assert blocks and all(k == k.strip() and k and "," not in k and not k.startswith("\ufeff") for k in blocks)


@FUZZ
@given(ids=st.lists(st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters=",\ufeff"),
                            min_size=1, max_size=10), min_size=1, max_size=3, unique=True))
def test_fuzzed_object_ids_round_trip_or_are_refused_on_write(ids):
    """An id (spaces inside included) the writer accepts reads back as itself."""
    from gpnet.errors import FileFormatError
    from gpnet.grasp.formats import format_gpnet_text, parse_gpnet_text

    blocks = {i: _box_grasps() for i in ids}
    try:
        text = format_gpnet_text(blocks)
    except FileFormatError:
        assert any(i != i.strip() or i.splitlines() != [i] or i.startswith("#") or _numbers(i) for i in ids)
        return
    back = parse_gpnet_text("\ufeff" + text)  # a byte-order mark is ignored too
    assert list(back) == ids
    for i in ids:
        np.testing.assert_allclose(back[i].centres, blocks[i].centres, atol=1e-12)


def _numbers(text: str) -> bool:
    """Blank-separated numbers: a grasp line with the wrong separator, not an id."""
    try:
        return len(text.split()) >= 2 and all(isinstance(float(f), float) for f in text.split())
    except ValueError:
        return False


@FUZZ
@given(data=st.data())
def test_fuzzed_cloud_arrays_read_or_fail_in_one_line(tmp_path_factory, data):
    from hypothesis.extra import numpy as hnp

    from gpnet.errors import FileFormatError
    from gpnet.io.clouds import read_cloud

    dtype = data.draw(st.sampled_from(["<f8", "<f4", "<i4", "|u1", "|b1", "<U3", "<c16", "|S2"]))
    shape = data.draw(hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=6))
    array = data.draw(hnp.arrays(np.dtype(dtype), shape))
    path = tmp_path_factory.mktemp("cloud") / "c.npy"
    np.save(path, array)
    try:
        points = read_cloud(path)
    except FileFormatError as exc:
        assert str(exc).startswith(str(path)) and "\n" not in str(exc)
    else:
        assert array.dtype.kind in "biuf" and array.ndim == 2 and array.shape[1] >= 3 and len(array) > 0
        assert not (array.shape[0] == 3 and array.shape[1] > 3)
        assert points.shape == (array.shape[0], 3) and points.dtype == np.float64


_CONFIG_KEYS = ["seed", "scenes_per_object", "views_per_scene", "protocol", "engine", "sampling", "views", "render",
                "n_pairs", "pitches", "max_rounds", "width", "height", "noise", "object", "density", "friction"]
_JSON = st.recursive(st.none() | st.booleans() | st.integers(-10**13, 10**13) | st.floats() | st.text(max_size=5),
                     lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.sampled_from(_CONFIG_KEYS), inner,
                                                                                 max_size=3), max_leaves=8)


@FUZZ
@given(value=_JSON)
def test_fuzzed_config_json_is_a_config_or_a_config_error(value):
    """``"sampling": null``, wrong types, huge counts: a ConfigError naming the field, never
    an AttributeError/TypeError from deep inside."""
    from gpnet.data.config import GenerateConfig
    from gpnet.errors import ConfigError
    from gpnet.sampling import SamplingConfig

    for kind in (GenerateConfig, SamplingConfig):
        try:
            config = kind.from_json(json.dumps(value))
        except ConfigError as exc:
            assert str(exc) and "\n" not in str(exc)
        else:
            assert isinstance(config, kind)


# ------------------------------------------------------------------ the top-level handler
def test_an_unexpected_error_is_one_line_and_debug_shows_the_traceback(ws, tmp_path, monkeypatch):
    import gpnet.sampling.run as sample_cmd  # the library call behind `gpnet sample`

    def boom(*args, **kwargs):
        raise RuntimeError("deep\n  inside")

    monkeypatch.setattr(sample_cmd, "load_sampling_object", boom)
    line = command_line(ws, "sample", tmp_path / "s.h5")
    run = gpnet(*line)
    assert (run.code, run.err) == (1, "error: RuntimeError: deep inside (run with --debug for the traceback)\n")
    run = gpnet("--debug", *line)
    assert run.code == 1 and run.err.startswith("Traceback (most recent call last):")
    assert "RuntimeError: deep" in run.err and run.errors == ["error: RuntimeError: deep inside (run with --debug for "
                                                              "the traceback)"]
    monkeypatch.setenv("GPNET_DEBUG", "1")
    assert "Traceback" in gpnet(*line).err
    monkeypatch.setattr(sample_cmd, "load_sampling_object", lambda *a, **k: (_ for _ in ()).throw(MemoryError()))
    monkeypatch.delenv("GPNET_DEBUG")
    run = gpnet(*line)
    assert run.err == "error: out of memory (MemoryError); ask for less (run with --debug for the traceback)\n"
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_exits_130_in_one_line_and_leaves_nothing(ws, tmp_path, monkeypatch):
    import gpnet.data.factory as factory
    import gpnet.render.run as render_run

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(render_run, "render_object", interrupt)
    monkeypatch.setattr(factory, "generate_dataset", interrupt)
    for command in ("render", "generate"):
        run = gpnet(*command_line(ws, command, tmp_path / command))
        assert (run.code, run.err) == (130, "interrupted\n"), str(run)
    assert list(tmp_path.iterdir()) == []  # the dataset folder it had created is gone


@pytest.mark.parametrize("args, message", [
    (["render"], r"^error: Missing argument '.*'\. \(see 'gpnet render --help'\)$"),
    (["nope"], r"^error: No such command 'nope'\. \(see 'gpnet --help'\)$"),
    (["render", ".", "--out", "x", "--views"], r"^error: Option '--views' requires an argument\.$"),
    (["objects", "synth", "--category", "box", "--out", "x", "--count", "1.5"], r"^error: Invalid value for '--count'"),
])
def test_a_bad_command_line_is_one_line_with_exit_code_1(ws, args, message):
    run = gpnet(*args)
    assert run.code == 1 and len(run.err.splitlines()) == 1 and re.search(message, run.err), str(run)


def test_a_group_without_a_command_prints_its_help(ws):
    run = gpnet("objects")
    assert run.code == 0 and "Usage: gpnet objects" in run.out and run.err == ""


def test_error_messages_are_one_line_even_when_the_library_says_more():
    from gpnet.cli.main import MAX_MESSAGE, one_line

    assert one_line("a\n  b\tc ") == "a b c"
    assert len(one_line("x" * 5000)) == MAX_MESSAGE


# ------------------------------------------------------------------ outputs: own, foreign, resumed, replaced
@pytest.mark.parametrize("command", ["render", "evaluate", "dataset export", "benchmark-planners"])
def test_an_own_output_is_replaced_a_foreign_one_only_with_overwrite(ws, tmp_path, command):
    out = tmp_path / "out"
    for _ in range(2):  # the second run replaces the first's folder
        run = gpnet(*command_line(ws, command, out))
        assert run.code == 0, str(run)
    assert not [p for p in tmp_path.iterdir() if p != out]
    foreign = tmp_path / "foreign"
    make_kind(foreign, "non-empty folder")
    before = snapshot(tmp_path)
    assert_refused(gpnet(*command_line(ws, command, foreign)), tmp_path, before, KIND_MESSAGE["non-empty folder"])
    run = gpnet(*command_line(ws, command, foreign), "--overwrite")
    assert run.code == 0 and not (foreign / "notes.txt").exists() and any(foreign.iterdir()), str(run)


def test_generate_resumes_its_dataset_and_refuses_other_folders(ws, tmp_path):
    import shutil

    out = tmp_path / "ds"
    shutil.copytree(ws.ds, out)
    run = gpnet(*command_line(ws, "generate", out))
    assert run.code == 0 and "(0 generated, 1 already done)" in run.out, str(run)
    foreign = tmp_path / "foreign"
    make_kind(foreign, "non-empty folder")
    before = snapshot(tmp_path)
    assert_refused(gpnet(*command_line(ws, "generate", foreign)), tmp_path, before,
                   r"is a non-empty folder that is not a gpnet dataset; refusing to write into it \(choose a new or "
                   r"empty folder, or pass --overwrite to replace it\)$")


def test_generate_leaves_no_dataset_when_no_object_was_written(ws, tmp_path):
    inputs = tmp_path / "in"
    inputs.mkdir()
    (inputs / "bad.obj").write_bytes((ws.bad / "garbage.obj").read_bytes())
    line = ["generate", "--objects", inputs, "--scenes", "1", "--views", "1", "--pairs", "5", "--pitches", "1"]
    run = gpnet(*line, "--out", tmp_path / "new" / "ds")
    assert run.code == 1 and "failed: bad:" in run.err and "Traceback" not in run.err, str(run)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in"]  # neither ds nor the parent it made
    (tmp_path / "empty").mkdir()
    assert gpnet(*line, "--out", tmp_path / "empty").code == 1
    assert list((tmp_path / "empty").iterdir()) == []  # given empty, left empty


def test_generate_overwrite_replaces_a_foreign_folder_and_keeps_objects_done_when_others_fail(ws, tmp_path):
    inputs = tmp_path / "in"
    inputs.mkdir()
    (inputs / "a.obj").write_bytes((ws.meshes / "a.obj").read_bytes())
    (inputs / "bad.obj").write_bytes((ws.bad / "garbage.obj").read_bytes())
    foreign = tmp_path / "foreign"
    make_kind(foreign, "non-empty folder")
    run = gpnet("generate", "--objects", inputs, "--scenes", "1", "--views", "1", "--pairs", "5", "--pitches", "1",
                "--out", foreign, "--overwrite")
    assert run.code == 1 and "failed: bad:" in run.err, str(run)
    assert (foreign / "objects" / "a.h5").is_file() and not (foreign / "notes.txt").exists()  # resumable
    assert sorted(p.name for p in tmp_path.iterdir()) == ["foreign", "in"]  # nothing moved aside is left


def test_objects_commands_resume_their_folder_and_refuse_others(ws, tmp_path):
    out = tmp_path / "objs"
    line = command_line(ws, "objects synth", out)
    assert gpnet(*line).code == 0
    run = gpnet(*line)
    assert run.code == 0 and "0 prepared, 1 skipped" in run.out
    run = gpnet(*command_line(ws, "objects prepare", out))  # another objects command adds to it
    assert run.code == 0 and sorted(p.name for p in out.iterdir()) == ["a", "box-s0-000"]
    foreign = tmp_path / "foreign"
    make_kind(foreign, "non-empty folder")
    before = snapshot(tmp_path)
    assert_refused(gpnet(*command_line(ws, "objects synth", foreign)), tmp_path, before,
                   "is a non-empty folder that is not a folder of prepared objects")
    garbage = ws.bad / "garbage.obj"
    run = gpnet("objects", "prepare", garbage, "--out", tmp_path / "none")
    assert run.code == 1 and "failed:" in run.err and not (tmp_path / "none").exists()


def test_train_refuses_its_own_run_without_resume_and_overwrite_starts_afresh(ws, tmp_path):
    out = tmp_path / "run"
    line = command_line(ws, "train", out)
    assert gpnet(*line).code == 0
    before = snapshot(tmp_path)
    assert_refused(gpnet(*line), tmp_path, before, "already holds a run; pass --resume")
    run = gpnet(*line, "--overwrite")
    assert run.code == 0 and (out / "checkpoints" / "last.pt").is_file(), str(run)


def test_demo_failing_leaves_nothing_and_puts_an_earlier_demo_back(ws, tmp_path, monkeypatch):
    import gpnet.demo_run as demo_cmd  # the library call behind `gpnet demo`
    from gpnet.errors import InputError

    def fail(*args, **kwargs):
        raise InputError("the object fell off the table")

    monkeypatch.setattr(demo_cmd, "demo_object", fail)
    run = gpnet(*command_line(ws, "demo", tmp_path / "new"))
    assert (run.code, run.errors) == (1, ["error: the object fell off the table"])
    assert list(tmp_path.iterdir()) == []
    earlier = tmp_path / "demo"
    earlier.mkdir()
    (earlier / "summary.json").write_text("{}")
    (earlier / "grasps.txt").write_text("a\n")
    before = snapshot(tmp_path)
    assert_refused(gpnet(*command_line(ws, "demo", earlier)), tmp_path, before, "fell off the table")


def test_a_sidecar_of_another_kind_is_refused_before_the_main_file(ws, tmp_path):
    os.mkfifo(tmp_path / "s.h5.config.json")
    before = snapshot(tmp_path)
    assert_refused(gpnet(*command_line(ws, "sample", tmp_path / "s.h5")), tmp_path, before, SPECIAL)


def test_grasp_files_with_a_bom_or_spaces_in_ids_are_read(ws, tmp_path):
    from gpnet.grasp.formats import format_gpnet_text

    meshes = tmp_path / "meshes"
    meshes.mkdir()
    (meshes / "my mug.obj").write_bytes((ws.meshes / "a.obj").read_bytes())
    predictions = tmp_path / "p.txt"
    predictions.write_text("\ufeff" + format_gpnet_text({"my mug": _box_grasps()}), encoding="utf-8")
    run = gpnet("simulate", predictions, "--objects", meshes)
    assert run.code == 0 and "my mug" in run.out, str(run)
    run = gpnet("view", "--grasps", predictions, "--object", "my mug", "--png", tmp_path / "v.png")
    assert run.code == 0 and (tmp_path / "v.png").is_file(), str(run)


# ------------------------------------------------------------------ the bounds, with their estimates
def test_sampling_bounds_name_the_cost_and_the_limit():
    from gpnet.errors import ConfigError
    from gpnet.sampling import SamplingConfig
    from gpnet.sampling.config import MAX_CANDIDATES, MAX_PAIRS

    with pytest.raises(ConfigError) as error:
        SamplingConfig(n_pairs=10_000_000)
    assert str(error.value) == (
        "SamplingConfig: n_pairs=10,000,000 x pitches=8 = 80,000,000 candidates would need ~41.6 GB of memory and "
        "~1.1 hours (Ferrari-Canny at ~2,500 pairs/s); the limit is 4,000,000 candidates (n_pairs <= 1,000,000, "
        "pitches <= 64)")
    assert SamplingConfig(n_pairs=MAX_PAIRS, pitches=MAX_CANDIDATES // MAX_PAIRS).n_pairs == MAX_PAIRS
    with pytest.raises(ConfigError, match="max_rounds must be <= 1,000"):
        SamplingConfig(max_rounds=10**6)
    assert "--" not in str(error.value)  # a library message names fields, not CLI flags


def test_view_bounds_name_the_cost_and_the_limit():
    from gpnet.errors import ConfigError
    from gpnet.render import ViewConfig
    from gpnet.render.views import MAX_PIXELS, check_view_count

    with pytest.raises(ConfigError, match=r"^ViewConfig: width x height = 100,000 x 100,000 = 10,000,000,000 pixels "
                                          r"would need ~1,000.0 GB of memory"):
        ViewConfig(width=100_000, height=100_000)
    with pytest.raises(ConfigError, match="8,192 per side"):
        ViewConfig(width=9000, height=10)
    assert ViewConfig(width=4096, height=4096).width * 4096 == MAX_PIXELS
    check_view_count(10_000, ViewConfig(width=32, height=24))
    with pytest.raises(ConfigError, match=r"^views: 10,001 views of 32 x 24 would need ~84 MB of memory and ~3 minutes; "
                                          r"the limit is 10,000 views and 4.0 GB of images$"):
        check_view_count(10_001, ViewConfig(width=32, height=24))
    with pytest.raises(ConfigError, match="would need ~4.4 GB"):  # few views, but too many pixels kept
        check_view_count(400, ViewConfig(width=1000, height=1000))


def test_generate_config_bounds_and_nested_configs():
    from gpnet.data.config import GenerateConfig, preset
    from gpnet.errors import ConfigError

    assert preset("paper").sampling.n_pairs == 25_000  # the paper preset is within the bounds
    with pytest.raises(ConfigError, match=r"^GenerateConfig: sampling must be a mapping of SamplingConfig settings, "
                                          r"got null$"):
        GenerateConfig.from_json('{"sampling": null}')
    with pytest.raises(ConfigError, match="views must be a mapping of ViewConfig settings, got list"):
        GenerateConfig.from_dict({"views": [320, 240]})
    with pytest.raises(ConfigError, match="scenes_per_object must be <= 100"):
        GenerateConfig(scenes_per_object=1000)
    with pytest.raises(ConfigError, match=r"2 scenes x 1,000,000 pairs x 4 pitches = 8,000,000 candidates per object "
                                          r".* ~44.4 hours of physics trials .*; the limit is 1,000,000 candidates"):
        GenerateConfig(sampling=GenerateConfig().sampling.replace(n_pairs=1_000_000))


def test_an_unknown_split_and_a_transposed_cloud_say_what_is_wrong(ws):
    from gpnet.data.splits import split_object_ids
    from gpnet.errors import GpnetError, InputError
    from gpnet.model.network import GPNetConfig, prepare_cloud

    assert split_object_ids(ws.ds, "train") + split_object_ids(ws.ds, "test") == ["a"]
    with pytest.raises(GpnetError, match=r"^unknown split 'bogus': a dataset's splits are train and test$"):
        split_object_ids(ws.ds, "bogus")
    with pytest.raises(InputError, match=r"got shape \(3, 500\), which looks transposed"):
        prepare_cloud(np.zeros((3, 500)), GPNetConfig.tiny())
