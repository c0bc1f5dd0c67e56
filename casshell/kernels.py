"""Calling small CasADi functions on numpy arrays fast: through preallocated buffers,
and as one compiled C function per mesh size for the maps in repeated use."""
from __future__ import annotations

import threading

import casadi as ca
import numpy as np

from .jit import compiled, jit_available

__all__ = ["BufferedFunction", "HotMap"]


class BufferedFunction:
    """Call a CasADi function on numpy arrays through preallocated buffers.

    Converting numpy arrays to CasADi matrices and back costs about 100 ns per number,
    which dominates the evaluation of the small mapped functions of continuation.  The
    buffer interface reads and writes the arrays in place (CasADi stores matrices column
    by column, i.e. as the C-ordered transpose).  Outputs are returned as fresh arrays.

    Each thread calls through its own buffer: a CasADi FunctionBuffer is evaluated
    without the GIL, on its own work vectors and memory object, so two threads
    evaluating one buffer at once exchange inputs and results and corrupt the heap (a
    crash later, at a free or at exit).  The buffers of the creating thread are made at
    once, those of another thread at its first call.
    """

    def __init__(self, f: ca.Function):
        for i in range(f.n_out()):  # the buffer holds nonzeros only: outputs must be dense
            if not f.sparsity_out(i).is_dense():
                raise ValueError(f"output {i} of {f.name()} is sparse; densify it")
        self.f = f
        self._local = threading.local()
        self._buffers()

    def _buffers(self) -> tuple:
        """This thread's (inputs, outputs, FunctionBuffer, its evaluation).  The buffer
        holds raw pointers into the arrays: it is kept with them and, the tuple being
        released from its last item, released before them (its evaluation first)."""
        f = self.f
        buf, evaluate = f.buffer()
        ins = [np.zeros((f.size2_in(i), f.size1_in(i))) for i in range(f.n_in())]
        outs = [np.zeros((f.size2_out(i), f.size1_out(i))) for i in range(f.n_out())]
        for i, a in enumerate(ins):
            buf.set_arg(i, memoryview(a))
        for i, a in enumerate(outs):
            buf.set_res(i, memoryview(a))
        self._local.buffers = slot = (ins, outs, buf, evaluate)
        return slot

    def __call__(self, *args):
        slot = getattr(self._local, "buffers", None)
        ins, outs, _, evaluate = self._buffers() if slot is None else slot
        for dst, src in zip(ins, args):
            cols, rows = dst.shape
            a = np.asarray(src, dtype=float)
            if a.shape == (rows, cols):
                dst[...] = a.T
            elif a.size == rows:  # one column for every column (or a scalar)
                dst[...] = a.reshape(1, rows)
            else:
                dst[...] = np.broadcast_to(a.reshape(rows, -1), (rows, cols)).T
        evaluate()
        out = [a.T.copy() for a in outs]
        return out[0] if len(out) == 1 else out


class HotMap:
    """``kernel`` (an SX function of one interval) mapped over ``n`` intervals and called
    through buffers, first as a map over ``scalar`` (the kernel compiled alone, or the
    kernel itself; made at the first call), and after ``after`` calls as one compiled
    C function of the whole map, the loop included: several times faster again, but
    compiled per ``n`` (once per machine, cached on disk), so only for sizes in
    repeated use."""

    AFTER = 8

    def __init__(self, kernel: ca.Function, n: int, scalar: ca.Function | None = None,
                 after: int | None = None):
        self.kernel, self.n = kernel, n
        self.after = self.AFTER if after is None else after
        self.calls = 0
        self._scalar = kernel if scalar is None else scalar
        self._f = None  # made at the first call (some maps of a system are never called)

    def __call__(self, *args):
        self.calls += 1
        if self.calls == self.after and jit_available():
            self._f = BufferedFunction(compiled(self.kernel.map(self.n)))
        elif self._f is None:
            self._f = BufferedFunction(self._scalar.map(self.n))
        return self._f(*args)
