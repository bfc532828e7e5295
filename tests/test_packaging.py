"""Packaging: every package directory is a package (so a wheel holds it), the console scripts are the CLI, a
missing extra is a one-line error that names it, and mpe2's envs are found under either version's names."""

import configparser
import pathlib
import sys

import pytest

import sb3_macd
from sb3_macd.cli import evaluate_main, train_main
from sb3_macd.envs.mpe2_compat import mpe2_env
from sb3_macd.extras import EXTRAS, MissingExtraError, require

ROOT = pathlib.Path(sb3_macd.__file__).parent
SETUP = configparser.ConfigParser()
SETUP.read(ROOT.parent / "setup.cfg")


def test_every_source_folder_is_a_package():
    # setup.cfg's ``packages = find:`` leaves a folder without __init__.py out of the wheel.
    for folder in {p.parent for p in ROOT.rglob("*.py")}:
        assert (folder / "__init__.py").is_file(), f"{folder} has no __init__.py: the wheel would leave it out"


def test_console_scripts_are_the_cli():
    scripts = dict(line.split(" = ") for line in SETUP["options.entry_points"]["console_scripts"].strip().splitlines())
    assert scripts == {"sb3-macd-train": "sb3_macd.cli:train_main", "sb3-macd-evaluate": "sb3_macd.cli:evaluate_main"}


@pytest.mark.parametrize("script", ["train.py", "evaluate.py"])
def test_help_and_version_answer_without_loading_torch(script):
    """The command lines parse before the library loads: ``--help`` and ``--version`` never import torch or SB3."""
    import subprocess

    probe = (
        "import runpy, sys\n"
        f"sys.argv = [{script!r}, sys.argv[1]]\n"
        "try:\n"
        f"    runpy.run_path({str(ROOT.parent / script)!r}, run_name='__main__')\n"
        "except SystemExit:\n"
        "    pass\n"
        "print(sorted(m for m in ('torch', 'stable_baselines3', 'scipy') if m in sys.modules))\n"
    )
    for flag in ("--help", "--version"):
        out = subprocess.run([sys.executable, "-c", probe, flag], capture_output=True, text=True, check=True).stdout
        assert out.strip().splitlines()[-1] == "[]", out
    version = subprocess.run([sys.executable, str(ROOT.parent / script), "--version"], capture_output=True, text=True)
    assert version.stdout.strip() == f"{script} (sb3-macd) {sb3_macd.__version__}"


def test_heavy_parts_are_extras_not_core():
    core = SETUP["options"]["install_requires"]
    extras = SETUP["options.extras_require"]
    for heavy, extra in (("ray", "sweep"), ("optuna", "sweep"), ("matplotlib", "viz"), ("imageio", "viz"), ("rl_zoo3", "zoo")):
        assert heavy not in core, f"{heavy} belongs in the [{extra}] extra"
        assert heavy in extras[extra]
    assert set(EXTRAS) <= set(extras), "every extra named in an error message must exist"
    assert not any(name in line for line in extras["test"].split() for name in ("benchmarl", "vmas", "torchrl"))


def test_the_peer_benchmark_without_its_extra_is_one_line_and_writes_nothing(without, capsys, monkeypatch):
    without("benchmarl")
    benchmarks = ROOT.parent / "benchmarks"
    monkeypatch.syspath_prepend(str(benchmarks))
    monkeypatch.setattr(sys, "argv", ["peer.py", "--quick"])
    import peer

    stored = (benchmarks / "RESULTS.md", benchmarks / "records" / "peer.json")
    before = [path.read_bytes() if path.is_file() else None for path in stored]
    with pytest.raises(SystemExit) as stop:
        peer.main()
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "sb3-macd[peer]" in err[-1]
    assert [path.read_bytes() if path.is_file() else None for path in stored] == before


@pytest.fixture
def without(monkeypatch):
    """Make modules unimportable, as if their extra were not installed."""

    def block(*names):
        for name in names:
            for loaded in [m for m in sys.modules if m == name or m.startswith(name + ".")]:
                monkeypatch.delitem(sys.modules, loaded)
            monkeypatch.setitem(sys.modules, name, None)  # import raises ImportError(name=name)

    return block


def test_require_names_the_extra(without):
    without("matplotlib")
    with pytest.raises(MissingExtraError, match=r"pip install 'sb3-macd\[viz\]'"):
        require("matplotlib", "viz")


def test_train_sweep_without_ray_is_one_line(without, capsys, tmp_path):
    without("ray")
    with pytest.raises(SystemExit) as stop:
        train_main(["--sweep", str(ROOT / "sweeps" / "smoke.yaml"), "--out", str(tmp_path / "sweep")])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "sb3-macd[sweep]" in err
    assert not (tmp_path / "sweep").exists(), "nothing is written before the missing extra is reported"


def test_evaluate_plot_without_matplotlib_is_one_line_before_any_episode(without, capsys, tmp_path):
    without("matplotlib")
    with pytest.raises(SystemExit) as stop:
        evaluate_main(
            [str(ROOT.parent / "models" / "navigation_n6_macd.zip"), "--plot", str(tmp_path / "curves.png"), "--episodes", "1"]
        )
    assert stop.value.code == 2
    out = capsys.readouterr()
    assert out.out == "" and len(out.err.strip().splitlines()) == 1 and "sb3-macd[viz]" in out.err


def test_mpe2_env_takes_the_newest_version():
    spread = mpe2_env("simple_spread")
    assert spread.__name__ in ("mpe2.simple_spread_v3", "mpe2.simple_spread_v4")
    assert mpe2_env("simple_tag").__name__.rsplit("_v", 1)[1] == spread.__name__.rsplit("_v", 1)[1]
    with pytest.raises(ValueError, match="no environment 'simple_nothing'"):
        mpe2_env("simple_nothing")


def test_readme_python_examples_run(tmp_path, monkeypatch):
    """Every ```python block of the README, as written, but for the training budget (seconds, not minutes)."""
    import re

    readme = (ROOT.parent / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, re.S)
    assert len(blocks) >= 1
    monkeypatch.chdir(tmp_path)
    for block in blocks:
        tiny = block.replace("model.learn(30_000)", "model.learn(512)").replace("episodes=20", "episodes=2")
        tiny = tiny.replace('MACDPPO("MACDPolicy", env,', 'MACDPPO("MACDPolicy", env, n_steps=32, batch_size=256, n_epochs=1,')
        assert tiny.count("n_steps=32") == block.count('MACDPPO("MACDPolicy", env,')
        exec(compile(tiny, "README.md", "exec"), {})
    assert (tmp_path / "macd.zip").is_file()


def test_every_figure_in_the_readme_prose_comes_from_a_results_section():
    """A decimal quoted in the README, prose or table, must appear in benchmarks/RESULTS.md or models/README.md,
    where a script wrote it: a figure changed there and not here fails. The results tables' cells must also stand in
    one row of RESULTS' Table I or II with the same team (the same N / predators v preys)."""
    import re

    repo = ROOT.parent
    readme = (repo / "README.md").read_text()
    results = (repo / "benchmarks" / "RESULTS.md").read_text()
    sources = results + (repo / "models" / "README.md").read_text()
    figures = set(re.findall(r"(?<![\w.])(\d+\.\d+)", readme))
    assert len(figures) > 20  # the check reads the README's figures at all
    assert sorted(f for f in figures if f not in sources) == []
    rows = {}
    for line in results.splitlines():
        if line.startswith("| ") and line.split("|")[1].strip() in ("6", "15", "20", "29", "3v1", "5v2", "7v2", "7v4"):
            rows.setdefault(line.split("|")[1].strip(), []).append(line)
    checked = 0
    for line in readme.splitlines():
        cells = [c.strip() for c in line.split("|")[1:-1]]
        if not cells or cells[0] not in rows:
            continue
        numbers = [n for c in cells[1:] for n in re.findall(r"\d+\.\d+", c)]
        assert any(all(n in row for n in numbers) for row in rows[cells[0]]), line
        checked += 1
    assert checked == 8  # Table I's four team sizes and Table II's four teams


@pytest.mark.skipif(not (ROOT.parent / ".git").exists(), reason="needs the source tree's git checkout")
def test_runs_are_never_tracked_as_a_folder_or_a_link():
    # 'runs/' matches only a folder: a symlink to another work tree's runs was once committed, and checking that
    # commit out deleted the runs folder it replaced (git removes ignored files in the way).
    import shutil
    import subprocess

    git = shutil.which("git")
    if git is None:
        pytest.skip("git not installed")
    found = subprocess.run([git, "check-ignore", "-q", "--no-index", "runs"], cwd=ROOT.parent)
    assert found.returncode == 0, "runs (a folder or a link) is not ignored by .gitignore"


#: sb3_macd's layers, lowest first: a module imports only from its own layer or below (type-only imports aside)
LAYERS = [
    {"version", "seeds", "extras", "methods", "signals"},
    {"registration", "envs", "wrappers"},
    {"supersuit_compat", "nn"},
    {"communication", "buffers", "policies"},
    {"serialization", "update"},
    {"ppo"},
    {"evaluation", "runs"},
    {"visualize"},
    {"training", "fairness"},
    {"sweeps", "zoo"},
    {"cli"},
    {"__init__"},
]


def _imports(tree):
    """The sb3_macd modules a file imports, leaving out ``if TYPE_CHECKING:`` blocks."""
    import ast

    skipped = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
               for n in ast.walk(node)}  # fmt: skip
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("sb3_macd."):
            yield node.module
        elif isinstance(node, ast.Import):
            yield from (a.name for a in node.names if a.name.startswith("sb3_macd."))


def test_the_package_keeps_its_layers_and_its_sizes():
    """No import of a higher layer from a lower one; no module over 400 lines, no function over 60 (ruff holds
    the complexity at 12, ruff.toml)."""
    import ast

    layer = {name: i for i, names in enumerate(LAYERS) for name in names}
    upward, large, long = [], [], []
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT)
        text = path.read_text()
        tree = ast.parse(text)
        own = layer[rel.parts[0].removesuffix(".py")]
        upward += [f"{rel} imports {m}" for m in _imports(tree) if layer[m.split(".")[1]] > own]
        if len(text.splitlines()) > 400:
            large.append(str(rel))
        long += [f"{rel}:{n.name}" for n in ast.walk(tree)
                 if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.end_lineno - n.lineno + 1 > 60]  # fmt: skip
    assert (upward, large, long) == ([], [], [])
