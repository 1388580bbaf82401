"""Several JAX processes (hosts) sharing one sweep: joining them, and bounded barriers.

A sweep split over P processes runs chunk `i` on process `i % P` (`ChunkStore.mine`), each on
its own local devices; nothing is communicated while chunks run. The processes only meet at
barriers (`barrier`): after process 0 has prepared the run folder, after the last chunk (then
process 0 writes the outputs), and once the outputs are written.

`join(coordinator, num_processes, process_id)` starts JAX's distributed runtime
(`jax.distributed.initialize`) with CPU collectives by gloo, so the same code runs several
processes on one CPU machine (a localhost coordinator, as the tests do) or one per host of a
cluster. It must run before anything touches a JAX device. With no arguments it joins only when
the environment is a multi-task SLURM step or Open MPI job (JAX's own cluster detection);
`HAPJAX_DISTRIBUTED=off` disables that.

Every wait is bounded: joining by `HAPJAX_CONNECT_TIMEOUT` seconds (default 300), a barrier by
`HAPJAX_BARRIER_TIMEOUT` seconds (default 86400: the final barrier waits for the slowest
process's chunks). A process that dies makes JAX's heartbeat stop the others; rerunning all of
them resumes from the chunks on disk.
"""

from __future__ import annotations

import os

from hapjax.errors import HapjaxError

CONNECT_TIMEOUT_S = 300
BARRIER_TIMEOUT_S = 86400
_count = {"barriers": 0}
_joined: dict = {}


def process_info() -> tuple[int, int]:
    """(process_index, process_count) of JAX, (0, 1) if JAX is not importable or not set up."""
    try:
        import jax

        return int(jax.process_index()), int(jax.process_count())
    except Exception:  # pragma: no cover - jax is a dependency; keep the runner generic
        return 0, 1


def _env_seconds(name: str, default: int) -> int:
    raw = os.environ.get(name)
    if raw is None or raw == "":
        return default
    try:
        v = int(float(raw))
    except ValueError:
        raise HapjaxError(f"{name}={raw!r} is not a number of seconds") from None
    if v < 1:
        raise HapjaxError(f"{name}={raw!r} must be at least 1 second")
    return v


def check_args(coordinator, num_processes, process_id):
    """Validate the three process options (all or none); returns them normalised or Nones.

    Raises:
      HapjaxError naming the option and the value.
    """
    given = [x is not None for x in (coordinator, num_processes, process_id)]
    if not any(given):
        return None, None, None
    if not all(given):
        missing = [n for n, g in zip(("--coordinator", "--num-processes", "--process-id"), given) if not g]
        raise HapjaxError("--coordinator, --num-processes and --process-id go together; missing "
                          + ", ".join(missing))
    coord = str(coordinator).strip()
    host, sep, port = coord.rpartition(":")
    if not sep or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise HapjaxError(f"--coordinator={coordinator!r} must be HOST:PORT with a port 1..65535")

    def as_int(x, name):
        if isinstance(x, bool):
            raise HapjaxError(f"{name}={x!r} is not an integer")
        try:
            return int(str(x).strip())
        except ValueError:
            raise HapjaxError(f"{name}={x!r} is not an integer") from None

    p = as_int(num_processes, "--num-processes")
    k = as_int(process_id, "--process-id")
    if p < 1:
        raise HapjaxError(f"--num-processes={num_processes!r} must be >= 1")
    if not 0 <= k < p:
        raise HapjaxError(f"--process-id={process_id!r} must be in 0..{p - 1}")
    return coord, p, k


def cluster_detected(env=None) -> bool:
    """A multi-task SLURM step or Open MPI job, where JAX can find the coordinator by itself."""
    env = os.environ if env is None else env
    if str(env.get("HAPJAX_DISTRIBUTED", "")).lower() in ("off", "0", "no", "false"):
        return False

    def many(name):
        try:
            return int(env.get(name, "1")) > 1
        except ValueError:
            return False

    slurm = "SLURM_STEP_ID" in env and many("SLURM_STEP_NUM_TASKS" if "SLURM_STEP_NUM_TASKS" in env
                                            else "SLURM_NTASKS")
    return slurm or many("OMPI_COMM_WORLD_SIZE")


def join(coordinator=None, num_processes=None, process_id=None) -> tuple[int, int]:
    """Start JAX's distributed runtime for this process, before any device is used.

    Args:
      coordinator: "HOST:PORT" of process 0's coordinator (it listens there).
      num_processes, process_id: P and this process's index k in 0..P-1.
      All three or none; none joins only on a detected cluster (`cluster_detected`).

    Returns:
      (process_index, process_count).

    Raises:
      HapjaxError: bad options, JAX already in use, or no connection within the timeout.
    """
    coord, p, k = check_args(coordinator, num_processes, process_id)
    auto = coord is None and cluster_detected()
    if coord is None and not auto:
        return process_info()
    want = ("auto",) if auto else (coord, p, k)
    if _joined:
        if _joined["args"] != want and not auto:
            raise HapjaxError(f"this Python process already joined {_joined['args']}; it cannot "
                              f"join {want} as well (start a new process)")
        return process_info()
    if p == 1:
        return process_info()
    import jax
    from jax._src import distributed

    if distributed.global_state.client is not None:  # initialised by the caller: use it
        _joined["args"] = want
        return process_info()
    timeout = _env_seconds("HAPJAX_CONNECT_TIMEOUT", CONNECT_TIMEOUT_S)
    try:
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
        if auto:
            jax.distributed.initialize(initialization_timeout=timeout)
        else:
            jax.distributed.initialize(coordinator_address=coord, num_processes=p, process_id=k,
                                       initialization_timeout=timeout)
    except Exception as e:  # noqa: BLE001 - JAX raises RuntimeError/ValueError/XlaRuntimeError
        msg = " ".join(str(e).split())[:300]
        where = "the detected cluster" if auto else f"{coord} as process {k} of {p}"
        if "before any JAX" in msg or "must be called before" in msg:
            msg = "JAX was already used in this process; join before any JAX computation"
        raise HapjaxError(f"cannot join the JAX processes at {where} ({msg})") from None
    _joined["args"] = want
    return process_info()


def barrier(name: str, process_count: int | None = None) -> None:
    """Wait until every JAX process reaches the barrier `name` (bounded; a no-op for one).

    Raises:
      HapjaxError: not every process arrived within HAPJAX_BARRIER_TIMEOUT seconds.
    """
    if (process_count is not None and process_count <= 1) or process_info()[1] <= 1:
        return          # one process (a store told of several by a test: nobody to wait for)
    _count["barriers"] += 1
    bid = f"{name}#{_count['barriers']}"
    timeout = _env_seconds("HAPJAX_BARRIER_TIMEOUT", BARRIER_TIMEOUT_S)
    from jax._src import distributed

    client = distributed.global_state.client
    try:
        if client is not None:
            client.wait_at_barrier(bid, timeout * 1000)
        else:  # pragma: no cover - a runtime without a client (not seen with jax >= 0.4.30)
            from jax.experimental import multihost_utils

            multihost_utils.sync_global_devices(bid)
    except Exception as e:  # noqa: BLE001
        msg = " ".join(str(e).split())[:200]
        raise HapjaxError(f"process {process_info()[0]}: the other processes did not reach barrier "
                          f"{name!r} within {timeout} s ({msg}); finished chunks are kept, rerun "
                          "every process to resume") from None
