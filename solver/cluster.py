"""Connecting to a Dask scheduler without hanging, and one clear error for every address.

``distributed.Client(address, timeout=…)`` does not bound its handshake: a listener that accepts
the connection and never answers blocks it for ever (and ``solver build-db`` holds the store's
writer lock meanwhile). :func:`check_scheduler` therefore probes the address first with Dask's
own ``comm.connect`` under an ``asyncio`` deadline, and every failure — a refused or silent port,
a listener answering garbage, ``ucx://`` without UCX-Py, ``tls://`` without certificates, a
malformed address — is a :class:`ClusterError` (an ``OSError``: the CLI prints it as one line).
:func:`wait_any` waits for results with a poll interval and fails when the cluster has had no
worker for :data:`NO_WORKERS_S` (a killed worker that nobody restarts would otherwise wait for
ever). Documented in docs/solver.md "Scaling".
"""

from __future__ import annotations

import asyncio
import time

#: connection (and handshake) deadline, s: a scheduler on a LAN answers in milliseconds
CONNECT_TIMEOUT_S = 10.0
#: how long a build waits with no worker in the cluster before giving up, s (a killed worker's
#: tasks run again on a worker that joins meanwhile); ``$EXOPARETO_DASK_NO_WORKER_S`` overrides it
NO_WORKERS_S = 60.0


def no_workers_s() -> float:
    """:data:`NO_WORKERS_S`, or ``$EXOPARETO_DASK_NO_WORKER_S`` (seconds > 0) when set."""
    import math
    import os

    raw = os.environ.get("EXOPARETO_DASK_NO_WORKER_S", "").strip()
    if not raw:
        return NO_WORKERS_S
    try:
        value = float(raw)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0 < value <= 86400):
        raise ClusterError(f"EXOPARETO_DASK_NO_WORKER_S={raw!r}: expected seconds in (0, 86400]")
    return value
#: poll interval of :func:`wait_any`, s
POLL_S = 2.0

#: address schemes Dask distributed knows (distributed.comm.registry)
SCHEMES = ("tcp", "tls", "ucx", "ws", "wss", "inproc")


class ClusterError(ConnectionError):
    """The Dask scheduler cannot be reached or the cluster cannot run the build."""


def _security_args(scheme: str) -> dict:
    """Connection arguments of ``distributed.Client`` for ``scheme`` (TLS: from the Dask config)."""
    from distributed.security import Security

    sec = Security()
    return sec.get_connection_args("client") if scheme in ("tls", "wss") else {}


def check_scheduler(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Raise :class:`ClusterError` unless a Dask scheduler answers at ``address`` within ``timeout_s``."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ClusterError("--executor dask needs Dask distributed: pip install 'exopareto[dask]'") from None
    if not isinstance(address, str):
        return   # a Client / cluster object made by the caller
    scheme, sep, rest = address.partition("://")
    if not sep or not rest:
        raise ClusterError(f"--scheduler {address!r}: expected SCHEME://HOST:PORT, e.g. tcp://127.0.0.1:8786")
    if scheme not in SCHEMES:
        raise ClusterError(f"--scheduler {address!r}: unknown scheme {scheme!r} (Dask knows {', '.join(SCHEMES)})")
    if scheme == "ucx":
        try:
            import ucxx  # noqa: F401
        except ImportError:
            try:
                import ucp  # noqa: F401
            except ImportError:
                raise ClusterError(f"--scheduler {address}: ucx:// needs UCX-Py (ucxx / distributed-ucxx), "
                                   "which is not installed; use tcp://") from None
    args = {}
    if scheme in ("tls", "wss"):
        args = _security_args(scheme)
        if not args.get("ssl_context"):
            raise ClusterError(f"--scheduler {address}: {scheme}:// needs certificates: set "
                               "distributed.comm.tls.ca-file, .client.cert and .client.key in the Dask "
                               "configuration (or DASK_DISTRIBUTED__COMM__TLS__… variables)")
    from distributed.comm import connect

    async def probe() -> None:
        comm = await connect(address, timeout=timeout_s, **args)
        await comm.close()

    t0 = time.monotonic()
    try:
        asyncio.run(asyncio.wait_for(probe(), timeout_s + 1.0))
    except (TimeoutError, asyncio.TimeoutError):
        raise ClusterError(f"--scheduler {address}: no Dask scheduler answered within "
                           f"{time.monotonic() - t0:.0f} s (connected but no handshake, or unreachable)") from None
    except Exception as exc:  # noqa: BLE001 - every failure of a foreign address is one line
        raise ClusterError(f"--scheduler {address}: not a Dask scheduler or unreachable "
                           f"({type(exc).__name__}: {_first_line(exc)})") from None


class _NoTraceback:
    """A logging filter for Dask distributed's own log handlers: no traceback, no empty record.

    When the scheduler dies mid-build, distributed's client logs its reconnection failures as
    ``ERROR`` records whose message is empty and whose traceback is three chained exceptions;
    the build's own one-line :class:`ClusterError` already says what happened."""

    def filter(self, record) -> bool:
        record.exc_info = None
        record.exc_text = None
        record.stack_info = None
        return bool(str(record.getMessage()).strip())


def quiet_tracebacks() -> None:
    """Install :class:`_NoTraceback` on the handlers of the ``distributed`` logger (once)."""
    import logging

    handlers = logging.getLogger("distributed").handlers or logging.getLogger().handlers
    for h in handlers:
        if not any(isinstance(f, _NoTraceback) for f in h.filters):
            h.addFilter(_NoTraceback())


def connect_client(address, timeout_s: float = CONNECT_TIMEOUT_S):
    """A ``distributed.Client`` on ``address`` (checked first by :func:`check_scheduler`)."""
    from distributed import Client

    quiet_tracebacks()

    if isinstance(address, Client):
        return address
    check_scheduler(address, timeout_s)
    scheme = address.partition("://")[0] if isinstance(address, str) else ""
    try:
        sec = None
        if scheme in ("tls", "wss"):
            from distributed.security import Security

            sec = Security()
        return Client(address, timeout=timeout_s, security=sec)
    except Exception as exc:  # noqa: BLE001
        raise ClusterError(f"--scheduler {address}: cannot start a Dask client "
                           f"({type(exc).__name__}: {_first_line(exc)})") from None


def nthreads(client, address) -> int:
    """The cluster's worker threads, asked with a deadline: a scheduler that stops answering
    (stopped, a dead link) blocked ``client.nthreads()`` for ever (measured: SIGSTOP of the
    scheduler mid-build, no exit in 135 s). :class:`ClusterError` when it does not answer."""
    try:
        return sum(client.nthreads(callback_timeout=CONNECT_TIMEOUT_S).values())
    except (TimeoutError, asyncio.TimeoutError):
        raise ClusterError(f"Dask cluster {address}: the scheduler stopped answering (no reply within "
                           f"{CONNECT_TIMEOUT_S:.0f} s); nothing was written") from None
    except Exception as exc:  # noqa: BLE001
        raise ClusterError(f"Dask cluster {address}: lost the scheduler ({type(exc).__name__}: "
                           f"{_first_line(exc)}); nothing was written") from None


def wait_any(client, futures, address) -> set:
    """The futures of ``futures`` that are done (at least one); :class:`ClusterError` when the
    cluster lost its scheduler or has had no worker for :data:`NO_WORKERS_S`."""
    from distributed import wait

    limit_s = no_workers_s()
    no_workers_since = None
    while True:
        try:
            done, _ = wait(list(futures), timeout=POLL_S, return_when="FIRST_COMPLETED")
            if done:
                return set(done)
        except (TimeoutError, asyncio.TimeoutError):
            pass
        except Exception as exc:  # noqa: BLE001
            lost = getattr(client, "status", "running") != "running"
            why = "lost the scheduler" if lost else "the cluster dropped the work"
            raise ClusterError(f"Dask cluster {address}: {why} ({type(exc).__name__}: {_first_line(exc).rstrip(':')}); "
                               "nothing was written") from None
        n = nthreads(client, address)
        if n:
            no_workers_since = None
        else:
            no_workers_since = no_workers_since or time.monotonic()
            if time.monotonic() - no_workers_since > limit_s:
                raise ClusterError(f"Dask cluster {address}: no worker for {limit_s:.0f} s (killed?); "
                                   "nothing was written")


def result(fut, address):
    """``fut.result()``, a worker's failure (killed worker, lost connection) as :class:`ClusterError`."""
    try:
        return fut.result()
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:  # noqa: BLE001
        if type(exc).__name__ in ("KilledWorker", "CommClosedError", "CancelledError", "FutureCancelledError",
                                  "TimeoutError", "OSError", "StreamClosedError"):
            raise ClusterError(f"Dask cluster {address}: {type(exc).__name__}: {_first_line(exc)}; "
                               "nothing was written") from None
        raise


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0][:200] if lines else type(exc).__name__
