"""What every ``dytem`` command shares: exit codes, the one-line error guard, number
formatting."""

from __future__ import annotations

import functools
import os

import typer

from .errors import printable

#: exit codes (README, "What is guaranteed")
EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_BUG, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


def os_error_line(exc: OSError) -> str:
    """One line for an OS error: the path(s) and the system's reason."""
    where = exc.filename if exc.filename is not None else ""
    if exc.filename2 is not None:
        where = f"{where} -> {exc.filename2}"
    reason = exc.strerror or str(exc)
    return printable(f"{where}: {reason}" if where else reason)


def guard(func):
    """Every failure is one ``error:`` line on stderr: bad input (ValidationError), an OS
    error (permissions, read-only or full file system, bad names) or a decode error exit
    2, Ctrl-C 130; anything else is a bug of dytem_fast: one line and exit 3
    (``DYTEM_TRACEBACK=1`` shows the traceback)."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        import warnings

        from .errors import ValidationError

        def one_line(message, category, filename, lineno, file=None, line=None):
            typer.echo(printable(f"warning: {message}"), err=True)

        try:
            with warnings.catch_warnings():
                warnings.showwarning = one_line  # plausibility warnings: one line each
                return func(*args, **kwargs)
        except typer.Exit:
            raise
        except ValidationError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(EXIT_INPUT)
        except KeyboardInterrupt:
            typer.echo("interrupted", err=True)
            raise typer.Exit(EXIT_INTERRUPTED)
        except OSError as exc:
            typer.echo(f"error: {os_error_line(exc)}", err=True)
            raise typer.Exit(EXIT_INPUT)
        except (UnicodeError, MemoryError) as exc:
            typer.echo(printable(f"error: {type(exc).__name__}: {exc}"), err=True)
            raise typer.Exit(EXIT_INPUT)
        except Exception as exc:
            if os.environ.get("DYTEM_TRACEBACK"):
                raise
            typer.echo(printable(f"error: internal error ({type(exc).__name__}: {exc}); please "
                                 "report it (DYTEM_TRACEBACK=1 shows the traceback)"), err=True)
            raise typer.Exit(EXIT_BUG)

    return wrapper


def fmt(value, unit: str) -> str:
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        return f"{value:.6g}" + ("" if unit in ("-", "") else f" {unit}")
    return str(value)


def parse_orders(text: str | None):
    """'0.5,1,2' -> (0.5, 1.0, 2.0); None stays None."""
    from .errors import ValidationError

    if text is None:
        return None
    try:
        vals = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ValidationError("--orders", text, "must be numbers separated by commas, e.g. 1,2,3") from None
    if not vals:
        raise ValidationError("--orders", text, "must name at least one order")
    return vals
