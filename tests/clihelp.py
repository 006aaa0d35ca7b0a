"""What the CLI tests share: run ``washout`` in-process and check its one-line errors."""

from washout.cli import main


def run(capsys, *argv):
    """``washout ARGV`` in-process: ``(exit code, stdout, stderr)``."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_error(capsys, *argv, needles=()):
    """Run, expect exit 2 with exactly one line on stderr containing every needle."""
    code, out, err = run(capsys, *argv)
    assert code == 2, (code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("washout: error: "), err
    assert "Traceback" not in err and "internal error" not in err
    for n in needles:
        assert n in err, (n, err)
    return err
