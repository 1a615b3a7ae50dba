"""``mrcr arena``: OMPL's Planner Arena (the ``plannerarena`` package, a Shiny
app) served on this machine with a database loaded.

Planner Arena reads the database named by its ``DATABASE`` setting (an
environment variable read when ``plannerarena.app`` is imported, and a module
global the app reads on every new session); :func:`serve` sets both and runs the
app with Shiny's ``run_app`` (uvicorn) on ``host:port``, in this process, until
it is interrupted (Ctrl-C, SIGTERM), when uvicorn shuts the server down and the
call returns. Nothing is written, and the database is only read.

``plannerarena`` is an optional dependency (``pip install 'mrcr-ompl[arena]'``).
"""

from __future__ import annotations

import errno
import logging
import os
import socket
from pathlib import Path

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())

DEFAULT_HOST = "127.0.0.1"
#: Planner Arena's own default port.
DEFAULT_PORT = 8888


class ArenaError(RuntimeError):
    """Planner Arena cannot be served: the package is missing, the port is taken
    or the database is not one Planner Arena reads. The message says which."""


def check_available() -> None:
    """Raise :class:`ArenaError` if ``plannerarena`` is not installed."""
    import importlib.util

    if importlib.util.find_spec("plannerarena") is None:
        raise ArenaError("Planner Arena is not installed: pip install 'mrcr-ompl[arena]'")


def check_port_free(port: int, host: str = DEFAULT_HOST) -> None:
    """Raise :class:`ArenaError` if ``host:port`` cannot be listened on now (another
    server holds it, or it needs privileges this process lacks)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        # As uvicorn binds: connections of a server that just stopped (TIME_WAIT)
        # do not hold the port, a listening socket does.
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as error:
            if error.errno == errno.EADDRINUSE:
                raise ArenaError(f"port {port} on {host} is already in use (another server is listening "
                                 f"there); give another --port") from error
            raise ArenaError(f"cannot listen on {host}:{port}: {error.strerror or error}") from error


def check_database(database: Path) -> None:
    """Raise :class:`ArenaError` unless ``database`` is an SQLite file with the
    tables Planner Arena reads (``experiments``, ``plannerConfigs``, ``enums``,
    ``runs``)."""
    import sqlite3

    if not database.is_file():
        raise ArenaError(f"{database}: no such file")
    try:
        connection = sqlite3.connect(f"{database.resolve().as_uri()}?mode=ro", uri=True)
        try:
            tables = {row[0] for row in connection.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        finally:
            connection.close()
    except sqlite3.DatabaseError as error:
        raise ArenaError(f"{database}: not an SQLite database ({error})") from error
    for table in ("experiments", "plannerConfigs", "enums", "runs"):
        if table not in tables:
            raise ArenaError(f"{database}: not a Planner Arena database: no table {table!r}")


def serve(database: Path, port: int = DEFAULT_PORT, host: str = DEFAULT_HOST) -> None:
    """Serve Planner Arena on ``host:port`` with ``database`` loaded, until interrupted.

    Parameters
    ----------
    database
        A Planner Arena database (e.g. written by ``mrcr compare``).
    port, host
        Where to listen; the default host is the loopback address, so only this
        machine can reach the page.

    Raises
    ------
    ArenaError
        Planner Arena is not installed, the database is not one it reads, or the
        port is taken.
    """
    check_available()
    check_database(database)
    check_port_free(port, host)
    path = str(database.resolve())
    os.environ["DATABASE"] = path
    import plannerarena.app as arena_app
    from shiny import run_app

    if run_app is None:  # shiny leaves it out where no server can run (Pyodide)
        raise ArenaError("this Python cannot run Shiny's server")
    arena_app.DATABASE = path  # in case the module was imported before the variable was set
    logger.info("Planner Arena on http://%s:%d with %s", host, port, path)
    run_app(arena_app.app, host=host, port=port, launch_browser=False, dev_mode=False, log_level="warning",
            app_dir=None)
