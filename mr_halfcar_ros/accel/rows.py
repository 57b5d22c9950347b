"""The batch step on a range of rows, for offline/pipeline.py: one plant period (hold the
commands, RK4, sample, record) of rows a..b with the plant kernels' own row loops
(accel/kernels.py), and a worker that shares a period's rows with the calling thread in chunks
taken from an atomic claim word, compiled without the GIL and never in numba's thread pool.

The worker thread lives in `worker_loop` for the whole run and meets the calling thread through
an int64 control array (`CTL_*`): the caller writes a job (rows, sample, ring slot; each field
a release store, the job's claim word first), then publishes its sequence number. The claim
word holds the job's tag (its number's low TAG_BITS bits) and the rows still unclaimed, as a
front and a back index. The worker claims chunks from the front, the caller from the back, by
compare-and-swap of the word: each thread keeps working on the same rows period after period
(only those where they meet change hands), since a row that moves to the other core takes its
state, its ring slots and its sums with it through the caches (on this project's 2-vCPU VMs
that halved what the second thread added). A chunk is up to ctl[CTL_CHUNK] rows (CHUNK; all
rows in one without a worker); near the end of a period a quarter of what is left, at least
MIN_CHUNK, so that the thread that ends first waits for a small chunk of the other's. Both
count the rows done; the caller goes on when all rows are done, without waiting for the worker
to have seen the job (a preempted worker costs nothing then), and a late worker claims nothing:
one that reads a field of the next job also reads that job's tag. A thread that slept through
2**TAG_BITS jobs and finds its old tag again notices it (the job number differs) and does the
rows it claimed with that job's fields.
Waiting spins on acquire loads with the x86 `pause` hint (none on other machines) and, after
_SPINS spins, sched_yield, so that a loaded machine's other threads get the CPU: a blocking
hand-over (a lock) costs ~70-100 us on this project's virtual machines (a sleeping vCPU's
wake-up), a quarter of a whole batch step.
Each row's arithmetic is the plant kernels' own, so the numbers do not depend on who runs it."""
from __future__ import annotations

import ctypes
import ctypes.util
import platform
from typing import Any

import numba
import numpy as np
from numba.core import cgutils
from numba.extending import intrinsic

from mr_halfcar_ros.accel.kernels import _leaf, _sample_rows, _step_rows, _step_work

ir = cgutils.ir           # llvmlite's IR builder types, as numba's code generator uses them

_nogil = numba.njit(cache=True, nogil=True)

# control array fields
(CTL_SEQ, CTL_NEXT, CTL_DONE, CTL_A, CTL_B, CTL_K, CTL_SLOT, CTL_QUIT, CTL_CHUNK,
 CTL_READY) = range(10)
CTL_SIZE = 16                   # (padding: the fields stay on their own cache line)
CHUNK = 16                      # rows per chunk on two threads (~10 us of plant work)
MIN_CHUNK = 4                   # the smallest chunk, near a period's end (module docstring)
ROW_BITS = 20                   # the claim word: tag (23 bits), front and back row (20 each)
TAG_BITS = 64 - 2 * ROW_BITS - 1
MAX_ROWS = (1 << ROW_BITS) - 1  # rows of one job at most (offline/batch.py: else the plain loop)
_ROW_MASK = MAX_ROWS
_TAG_MASK = (1 << TAG_BITS) - 1
_X86 = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686")
_SPINS = 2000                   # pauses before a waiting thread starts yielding the CPU


def sched_yield_address() -> int:
    """libc's sched_yield, called by address from the compiled waits (an argument, so that the
    compiled code stays cacheable across processes); 0 where there is none (no yield)."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None)
        return int(ctypes.cast(libc.sched_yield, ctypes.c_void_p).value or 0)
    except (OSError, AttributeError):
        return 0


# ------------------------------------------------------------------------- atomics, waits
def _item_pointer(context, builder, aryty, ary_val, index):
    ary = context.make_array(aryty)(context, builder, ary_val)
    return cgutils.get_item_pointer(context, builder, aryty, ary, [index])


def _load_acquire_typer(typingctx, arr, i):
    def codegen(context, builder, sig, args):
        ptr = _item_pointer(context, builder, sig.args[0], args[0], args[1])
        return builder.load_atomic(ptr, "acquire", 8)
    return arr.dtype(arr, i), codegen


def _store_release_typer(typingctx, arr, i, v):
    def codegen(context, builder, sig, args):
        ptr = _item_pointer(context, builder, sig.args[0], args[0], args[1])
        builder.store_atomic(args[2], ptr, "release", 8)
        return context.get_dummy_value()
    return numba.types.void(arr, i, v), codegen


def _fetch_add_typer(typingctx, arr, i, v):
    def codegen(context, builder, sig, args):
        ptr = _item_pointer(context, builder, sig.args[0], args[0], args[1])
        return builder.atomic_rmw("add", ptr, args[2], "seq_cst")
    return arr.dtype(arr, i, v), codegen


def _compare_exchange_typer(typingctx, arr, i, expected, v):
    def codegen(context, builder, sig, args):
        ptr = _item_pointer(context, builder, sig.args[0], args[0], args[1])
        pair = builder.cmpxchg(ptr, args[2], args[3], "seq_cst", "seq_cst")
        return builder.extract_value(pair, 1)
    return numba.types.boolean(arr, i, expected, v), codegen


def _relax_typer(typingctx, spins, yield_fn):
    """The x86 `pause` hint; past _SPINS spins, also sched_yield (by address, unless 0)."""
    def codegen(context, builder, sig, args):
        if _X86:
            pause = cgutils.get_or_insert_function(
                builder.module, ir.FunctionType(ir.VoidType(), []), "llvm.x86.sse2.pause")
            builder.call(pause, [])
        fnty = ir.FunctionType(ir.IntType(32), [])
        late = builder.icmp_signed(">", args[0], ir.Constant(args[0].type, _SPINS))
        known = builder.icmp_signed("!=", args[1], ir.Constant(args[1].type, 0))
        with builder.if_then(builder.and_(late, known)):
            builder.call(builder.inttoptr(args[1], fnty.as_pointer()), [])
        return context.get_dummy_value()
    return numba.types.void(spins, yield_fn), codegen


# (typed as Any: the intrinsics' Python signature starts with numba's typing context)
_load_acquire: Any = intrinsic(_load_acquire_typer)
_store_release: Any = intrinsic(_store_release_typer)
_fetch_add: Any = intrinsic(_fetch_add_typer)
_compare_exchange: Any = intrinsic(_compare_exchange_typer)
_relax: Any = intrinsic(_relax_typer)


@_nogil
def publish(ctl, field, value):
    """ctl[field] = value, visible to the other thread after everything written before it."""
    _store_release(ctl, field, value)


@_leaf
def claim_word(seq, front, back):
    """The claim word of job `seq` with rows front..back unclaimed (module docstring)."""
    return ((seq & _TAG_MASK) << (2 * ROW_BITS)) | (front << ROW_BITS) | back


@_nogil
def start_job(ctl, seq, a, b, k, slot, chunk):
    """Write job `seq`, plant period k of rows a..b (b <= MAX_ROWS) into ring slot `slot` in
    chunks of up to `chunk` rows, and publish it (CTL_SEQ, last). Release stores in this order
    (plain moves on x86, which the compiler may neither reorder nor merge): a worker still in
    the previous job that sees any new field sees the new claim word too, and claims nothing."""
    _store_release(ctl, CTL_NEXT, claim_word(seq, a, b))
    _store_release(ctl, CTL_DONE, 0)
    _store_release(ctl, CTL_A, a)
    _store_release(ctl, CTL_B, b)
    _store_release(ctl, CTL_K, k)
    _store_release(ctl, CTL_SLOT, slot)
    _store_release(ctl, CTL_CHUNK, chunk)
    _store_release(ctl, CTL_SEQ, seq)


@_nogil
def wait_until_done(ctl, rows, yield_fn):
    """Spin until the job's `rows` are done."""
    spins = 0
    while _load_acquire(ctl, CTL_DONE) < rows:
        spins += 1
        _relax(spins, yield_fn)


# ------------------------------------------------------------------------------ row work
@_leaf
def hold_rows(commands, a, b, currents, clipped, i_max):
    """PlantSimulator.apply_currents for rows a..b: commands (N, 2) held in `currents` from now
    on; a non-finite one keeps the previous current, one outside [0, i_max] is clipped; each
    such entry counts in `clipped` (N,)."""
    for j in range(a, b):
        for c in range(2):
            v = commands[j, c]
            if not np.isfinite(v):
                clipped[j] += 1
            elif v < 0.0:
                clipped[j] += 1
                currents[j, c] = 0.0
            elif v > i_max:
                clipped[j] += 1
                currents[j, c] = i_max
            else:
                currents[j, c] = v


@_leaf
def record_rows(truth, a, b, k, summed, sums, sig, traces, rec):
    """run_batch's records of sample k for rows a..b: sums (N, n_sig) += truth[:, sig]**2 when
    `summed` (the evaluation window), traces[i, k, j] = truth[j, rec[i]]."""
    if summed:
        for j in range(a, b):
            for i in range(sig.shape[0]):
                v = truth[j, sig[i]]
                sums[j, i] += v * v
    for i in range(rec.shape[0]):
        for j in range(a, b):
            traces[i, k, j] = truth[j, rec[i]]


@_nogil
def record_all(truth, k, summed, sums, sig, traces, rec):
    record_rows(truth, 0, truth.shape[0], k, summed, sums, sig, traces, rec)


@_leaf
def period_rows(x, a, b, k, dt, substeps, n_samples, k_eval, road, commands, currents,
                clipped, i_max, polys, P, g, truth, clean, sums, sig, traces, rec, times, w, kw,
                ds):
    """Plant period k of rows a..b, in place: hold `commands` (hold_rows); unless k is the last
    sample, RK4 from k dt to k dt + dt (as kernels.step; times, w, kw: its work arrays,
    kernels._step_work), the truth and clean readings at (k + 1) dt into rows a..b of `truth`,
    `clean` (as kernels.sample; ds: its work row) and that sample's records (record_rows)."""
    hold_rows(commands, a, b, currents, clipped, i_max)
    if k + 1 >= n_samples or b <= a:
        return
    _step_rows(x, a, b, times, dt, substeps, road, currents, polys, P, w, kw)
    _sample_rows(x, a, b, (k + 1) * dt, road, currents, P, g, truth, clean, ds)
    record_rows(truth, a, b, k + 1, k + 1 >= k_eval, sums, sig, traces, rec)


@_nogil
def take_chunks(ctl, seq, from_back, x, dt, substeps, n_samples, k_eval, road, commands,
                currents, clipped, i_max, polys, P, g, ring_truth, ring_clean, sums, sig,
                traces, rec):
    """Chunks of job `seq` from the front of its unclaimed rows (the worker) or from their back
    (`from_back`, the caller) until none is left or the claim word is another job's; -> rows
    done here. A chunk is claimed by a compare-and-swap of the claim word (module docstring),
    so a thread that comes late to a job (the caller finished it and published the next one)
    claims nothing, unless the tag came round again: it then goes on in the job that carries
    its tag. Below 4 chunks' worth of rows left, a chunk is a quarter of what is left (at least
    MIN_CHUNK rows): the thread that ends first waits for at most a small chunk of the other's.
    The job's work arrays are made once per job, not per chunk."""
    done = 0
    a0 = b0 = 0                      # rows claimed, not yet done
    ds = np.empty(x.shape[1])
    while True:
        a, b, k = _load_acquire(ctl, CTL_A), _load_acquire(ctl, CTL_B), _load_acquire(ctl, CTL_K)
        slot, chunk = _load_acquire(ctl, CTL_SLOT), _load_acquire(ctl, CTL_CHUNK)
        guided = chunk < b - a       # False when one chunk holds all the rows (no worker)
        times, w, kw = _step_work(k * dt, dt, substeps, x.shape[1])
        truth, clean = ring_truth[slot], ring_clean[slot]
        tag = seq & _TAG_MASK
        while True:
            if b0 > a0:              # done with the fields of the job that they are of
                period_rows(x, a0, b0, k, dt, substeps, n_samples, k_eval, road, commands,
                            currents, clipped, i_max, polys, P, g, truth, clean, sums, sig,
                            traces, rec, times, w, kw, ds)
                _fetch_add(ctl, CTL_DONE, b0 - a0)
                done += b0 - a0
                a0 = b0 = 0
            cur = _load_acquire(ctl, CTL_NEXT)
            front, back = (cur >> ROW_BITS) & _ROW_MASK, cur & _ROW_MASK
            if (cur >> (2 * ROW_BITS)) != tag or front >= back:
                return done
            left = back - front
            step = chunk
            if guided and left < 4 * chunk:
                step = max(MIN_CHUNK, left >> 2)
            step = min(step, left)
            if from_back:
                lo, new = back - step, cur - step
            else:
                lo, new = front, cur + (step << ROW_BITS)
            if not _compare_exchange(ctl, CTL_NEXT, cur, new):
                continue
            a0, b0 = lo, lo + step
            if _load_acquire(ctl, CTL_SEQ) != seq:
                break                # the tag came round again: rows of a later job claimed
        # that job cannot end without these rows: wait until it is published, take its fields
        spins = 0
        now = _load_acquire(ctl, CTL_SEQ)
        while now == seq or (now & _TAG_MASK) != tag:
            spins += 1
            _relax(spins, 0)
            now = _load_acquire(ctl, CTL_SEQ)
        seq = now


@_nogil
def finish_job(ctl, seq, yield_fn, x, dt, substeps, n_samples, k_eval, road, commands,
               currents, clipped, i_max, polys, P, g, ring_truth, ring_clean, sums, sig, traces,
               rec):
    """The calling thread's part of job `seq`: the chunks it can take (take_chunks), then wait
    until all the job's rows are done; -> rows done here."""
    done = take_chunks(ctl, seq, True, x, dt, substeps, n_samples, k_eval, road, commands,
                       currents, clipped, i_max, polys, P, g, ring_truth, ring_clean, sums, sig,
                       traces, rec)
    wait_until_done(ctl, _load_acquire(ctl, CTL_B) - _load_acquire(ctl, CTL_A), yield_fn)
    return done


@_nogil
def worker_loop(ctl, yield_fn, x, dt, substeps, n_samples, k_eval, road, commands, currents,
                clipped, i_max, polys, P, g, ring_truth, ring_clean, sums, sig, traces, rec):
    """The worker thread's whole run: say READY, wait for a new job, take its chunks; until
    QUIT."""
    _store_release(ctl, CTL_READY, 1)
    seq = 0
    while True:
        spins = 0
        while _load_acquire(ctl, CTL_SEQ) == seq and _load_acquire(ctl, CTL_QUIT) == 0:
            spins += 1
            _relax(spins, yield_fn)
        if _load_acquire(ctl, CTL_QUIT) != 0:
            return
        seq = _load_acquire(ctl, CTL_SEQ)
        take_chunks(ctl, seq, False, x, dt, substeps, n_samples, k_eval, road, commands,
                    currents, clipped, i_max, polys, P, g, ring_truth, ring_clean, sums, sig,
                    traces, rec)

