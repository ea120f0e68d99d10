"""An exit that needs no GIL: a POSIX timer that, unless cancelled, ends the process.

For :func:`fes_sim.ros.process.clean_up`'s watchdog. Fast DDS can busy-wait in
``destroy_participant`` holding the GIL, and then no Python code runs again:
no thread, signal handler or SIGTERM of Python's can end the process.
:func:`arm_exit` arms a timer (``timer_create``, ``SIGEV_THREAD``) whose
function glibc calls on a thread of its own, in C. Through ctypes, without a
compiler, and with one argument only (a ``union sigval``): the function is
``setcontext`` and the argument a context that ``makecontext`` prepared to
call ``write(2, message)`` on a stack of its own, then (its ``uc_link``) a
second context that calls ``_exit(code)``.

Linux with glibc on x86-64 (tested) or aarch64 only: elsewhere (or when a
function is missing) :func:`arm_exit` returns None. The facts it rests on,
both the System V ABI of x86-64 and AAPCS64: a ``union sigval`` (8 bytes,
int or pointer) passed by value travels in the first integer register,
where ``setcontext`` finds its ``const ucontext_t *`` argument; glibc's
``makecontext`` passes each argument as a 64-bit register value, so that a
pointer and a length reach ``write`` whole.
"""

import ctypes
import functools
import os
import platform
import sys
from typing import Any, Optional

# <time.h> and <signal.h> of Linux.
_CLOCK_MONOTONIC = 1
_SIGEV_THREAD = 2
# Bytes reserved for one ucontext_t (glibc: 968 on x86-64, 4560 on aarch64) and for the
# stack of each context (write and _exit need well under a KiB of it).
_UCONTEXT_BYTES = 8192
_STACK_BYTES = 65536
_ALIGN = 64


class _Sigval(ctypes.Union):
    _fields_ = [('sival_int', ctypes.c_int), ('sival_ptr', ctypes.c_void_p)]


class _SigevThread(ctypes.Structure):
    _fields_ = [('function', ctypes.c_void_p), ('attribute', ctypes.c_void_p)]


class _SigevUnion(ctypes.Union):
    # glibc pads the union to 64 bytes of struct sigevent in all: 12 ints on 64-bit Linux.
    _fields_ = [('pad', ctypes.c_int * 12), ('tid', ctypes.c_int),
                ('thread', _SigevThread)]


class _Sigevent(ctypes.Structure):
    """Linux's struct sigevent on a 64-bit machine (64 bytes)."""

    _fields_ = [('sigev_value', _Sigval), ('sigev_signo', ctypes.c_int),
                ('sigev_notify', ctypes.c_int), ('un', _SigevUnion)]


class _Timespec(ctypes.Structure):
    _fields_ = [('tv_sec', ctypes.c_long), ('tv_nsec', ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [('it_interval', _Timespec), ('it_value', _Timespec)]


class _ContextHead(ctypes.Structure):
    """The first fields of glibc's ucontext_t on 64-bit Linux (uc_flags, uc_link, uc_stack)."""

    _fields_ = [('uc_flags', ctypes.c_ulong), ('uc_link', ctypes.c_void_p),
                ('ss_sp', ctypes.c_void_p), ('ss_flags', ctypes.c_int),
                ('ss_size', ctypes.c_size_t)]


# The buffers of each timer that fired as it was cancelled, never freed: its exit may
# still be running on them.
_KEPT: list[Any] = []


class ExitTimer:
    """An armed exit: :meth:`cancel` it in time and the process goes on."""

    def __init__(self, libc: Any, timer: ctypes.c_void_p, buffers: list[Any]) -> None:
        self._libc = libc
        self._timer: Optional[ctypes.c_void_p] = timer
        self._buffers = buffers     # the contexts, their stacks and the message

    def cancel(self) -> None:
        """Disarm and delete the timer (again: nothing)."""
        if self._timer is None:
            return
        old = _Itimerspec()
        if self._libc.timer_settime(self._timer, 0, ctypes.byref(_Itimerspec()),
                                    ctypes.byref(old)) != 0 or \
                (old.it_value.tv_sec == 0 and old.it_value.tv_nsec == 0):
            _KEPT.append(self._buffers)     # it has fired (or may have)
        self._libc.timer_delete(self._timer)
        self._timer = None
        self._buffers = []


@functools.lru_cache(maxsize=None)
def _libc() -> Any:
    """Glibc with the functions an exit timer calls, typed; None where there is none."""
    if not sys.platform.startswith('linux') or platform.machine() not in ('x86_64', 'aarch64') \
            or ctypes.sizeof(ctypes.c_void_p) != 8 or ctypes.sizeof(_Sigevent) != 64:
        return None
    try:
        if not os.confstr('CS_GNU_LIBC_VERSION'):
            return None
        libc = ctypes.CDLL(None, use_errno=True)
        for name, args in (('timer_create', (ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)),
                           ('timer_settime', (ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p,
                                              ctypes.c_void_p)),
                           ('timer_delete', (ctypes.c_void_p,)),
                           ('getcontext', (ctypes.c_void_p,))):
            function = getattr(libc, name)
            function.argtypes = args
            function.restype = ctypes.c_int
        libc.makecontext.restype = None     # variadic: no argtypes
        for name in ('setcontext', 'write', '_exit'):
            getattr(libc, name)
    except (AttributeError, OSError, ValueError):
        return None
    return libc


def _context(libc: Any, buffers: list[Any], link: Optional[int], function: Any,
             *args: Any) -> int:
    """Address of a new context that calls ``function(*args)``, then resumes ``link``.

    Its buffers are added to ``buffers``, to be kept while it may run.
    """
    buffer = ctypes.create_string_buffer(_UCONTEXT_BYTES + _ALIGN)
    stack = ctypes.create_string_buffer(_STACK_BYTES)
    buffers.extend((buffer, stack))
    address = (ctypes.addressof(buffer) + _ALIGN - 1) // _ALIGN * _ALIGN
    if libc.getcontext(address) != 0:
        raise OSError(ctypes.get_errno(), 'getcontext failed')
    head = _ContextHead.from_address(address)
    head.uc_link = link
    head.ss_sp = ctypes.addressof(stack)
    head.ss_flags = 0
    head.ss_size = _STACK_BYTES
    libc.makecontext(ctypes.c_void_p(address), ctypes.cast(function, ctypes.c_void_p),
                     ctypes.c_int(len(args)), *args)
    return address


def arm_exit(delay_s: float, code: int, message: str) -> Optional[ExitTimer]:
    """In ``delay_s`` (s, monotonic), write ``message`` on fd 2 and ``_exit(code)``.

    Natively, whatever Python's threads do then (see the module). Python's own
    buffers are not flushed then: flush them first. Returns the timer to
    cancel, or None where there is no such timer (this is not Linux with glibc
    on x86-64 or aarch64, or the timer could not be made).
    """
    libc = _libc()
    if libc is None:
        return None
    text = ctypes.create_string_buffer(message.encode(errors='replace'))
    buffers = [text]
    try:
        end = _context(libc, buffers, None, libc._exit, ctypes.c_long(code))
        say = _context(libc, buffers, end, libc.write, ctypes.c_long(2), ctypes.c_void_p(
            ctypes.addressof(text)), ctypes.c_long(len(text.value)))
    except OSError:
        return None
    event = _Sigevent()
    event.sigev_notify = _SIGEV_THREAD
    event.sigev_value.sival_ptr = say
    event.un.thread.function = ctypes.cast(libc.setcontext, ctypes.c_void_p).value
    event.un.thread.attribute = None
    timer = ctypes.c_void_p()
    if libc.timer_create(_CLOCK_MONOTONIC, ctypes.byref(event), ctypes.byref(timer)) != 0:
        return None
    armed = ExitTimer(libc, timer, buffers)
    when = _Itimerspec()     # it_interval zero: once
    # (an it_value of zero would disarm the timer: at least 1 ns)
    when.it_value.tv_sec, when.it_value.tv_nsec = divmod(max(1, round(delay_s * 1e9)), 10**9)
    if libc.timer_settime(timer, 0, ctypes.byref(when), None) != 0:
        armed.cancel()
        return None
    return armed
