"""The CLI's contract for bad input, as the command tests check it."""

from cdpr_gym.cli import main


def one_line_error(capsys, argv: list[str]) -> str:
    """Run `cdpr argv`; the single stderr line `cdpr <cmd>: ...` after checking the exit status is 2 and that
    nothing else was said (no traceback, view line or progress bar)."""
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse rejects the value before the command runs
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"cdpr {argv[0]}: "), err
    return lines[0]
