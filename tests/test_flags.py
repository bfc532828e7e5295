"""Every flag of train.py and evaluate.py is honoured or refused, in every mode: the parsers' actions walked."""

import argparse

import pytest

from sb3_macd.cli import (
    EVALUATE_SWEEP_FLAGS,
    GRID_FLAGS,
    REQUIRES,
    TRAIN_MODES,
    evaluate_main,
    evaluate_parser,
    refuse_unused,
    train_main,
    train_parser,
)


def given(action: argparse.Action):
    """A value for ``action`` other than its default, as parsing would store it."""
    if action.nargs == 0:
        return not action.default
    if action.choices:
        return next(c for c in action.choices if c != action.default)
    if action.type is int or action.default == 0 or isinstance(action.default, int):
        return (action.default or 0) + 2
    value = "x.png" if action.dest in ("plot", "attention") else "x.gif" if action.dest == "render" else "x"
    return [value] if action.nargs in ("+", "*") else value


def walk(parser, base: list[str], mode: str, honoured: set[str]):
    """Each action alone on top of ``base``: refused iff ``mode`` does not honour it."""
    for action in parser._actions:
        if action.dest in ("help", "version", "sweep", "tune"):  # help and version exit while parsing
            continue
        args = parser.parse_args(base)
        setattr(args, action.dest, given(action))
        if action.dest in honoured:
            needed = REQUIRES.get(action.dest)
            if needed:  # a flag that only means something beside another one gets it
                setattr(args, needed, given(next(a for a in parser._actions if a.dest == needed)))
            refuse_unused(parser, args, mode, honoured)
        else:
            with pytest.raises(ValueError, match="does not apply"):
                refuse_unused(parser, args, mode, honoured)
        yield action.dest


def test_train_flags_in_every_mode():
    parser = train_parser()
    everything = {a.dest for a in parser._actions} - {"help", "version"}
    seen = set(walk(parser, [], "single", everything - GRID_FLAGS))
    for mode, honoured in TRAIN_MODES.items():
        seen |= set(walk(parser, [mode, "spec.yaml"], mode, honoured))
    assert seen == everything - {"sweep", "tune"}


def test_evaluate_flags_in_both_modes():
    parser = evaluate_parser()
    everything = {a.dest for a in parser._actions} - {"help", "version"}
    walk_models = set(walk(parser, ["m.zip"], "models", everything - {"sweep"}))
    walk_sweep = set(walk(parser, ["--sweep", "runs/x"], "--sweep", EVALUATE_SWEEP_FLAGS))
    assert walk_models == walk_sweep == everything - {"sweep"}


@pytest.mark.parametrize(
    "main, argv, message",
    [
        (train_main, ["--sweep", "s.yaml", "--overwrite"], "--overwrite does not apply with --sweep"),
        (train_main, ["--tune", "s.yaml", "--device", "cuda"], "--device does not apply with --tune"),
        (train_main, ["--trials", "4"], "--trials does not apply to a single run"),
        (train_main, ["--address", "h:1"], "--address does not apply to a single run"),
        (evaluate_main, ["--sweep", "runs/x", "--stochastic"], "--stochastic does not apply with --sweep"),
        (evaluate_main, ["--sweep", "runs/x", "--baseline", "m.zip"], "--baseline does not apply with --sweep"),
        (evaluate_main, ["m.zip", "--agent", "2"], "--agent needs --attention"),
    ],
)
def test_a_refused_flag_is_one_line_before_any_work(main, argv, message, capsys):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
