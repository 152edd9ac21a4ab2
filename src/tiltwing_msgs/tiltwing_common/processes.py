"""Start node processes and always end them: SIGINT, then SIGTERM, then SIGKILL.

Children are started with the caller's environment plus overrides; on the PyPI-wheel
install they must run under the same venv interpreter (its bootstrapper guard variable
is inherited), which `NodeAction.command(sys.executable)` arranges.
"""
import contextlib
import fcntl
import os
import signal
import subprocess
import sys
import threading
import time
from typing import Dict, List, Optional


DOMAIN_LOCK_DIR = '/tmp/tiltwing-ros-domains'


@contextlib.contextmanager
def private_domain(first: int = 1, last: int = 101):
    """Hold a ROS_DOMAIN_ID no other holder on this machine has (a lock file per id).

    Tests, benchmarks and concurrent runs each take their own, so their graphs never meet.
    """
    os.makedirs(DOMAIN_LOCK_DIR, exist_ok=True)
    for domain in range(first, last + 1):
        f = open(os.path.join(DOMAIN_LOCK_DIR, f'{domain}.lock'), 'w')
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        try:
            yield domain
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
            f.close()
        return
    raise RuntimeError(f'no free ROS domain id in {first}..{last} on this machine')


def _die_with_parent():
    """In the child: get SIGTERM when the parent dies, so no node outlives its supervisor."""
    try:
        import ctypes
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class ManagedProcess:
    def __init__(self, label: str, argv: List[str], env: Dict[str, str], log_path: Optional[str]):
        self.label = label
        self.argv = argv
        self.log_path = log_path
        self._log = open(log_path, 'wb') if log_path else None
        out = self._log if self._log else subprocess.PIPE
        self.proc = subprocess.Popen(argv, env=env, stdout=out, stderr=subprocess.STDOUT,
                                     start_new_session=True, preexec_fn=_die_with_parent)
        self._pump = None
        self._interrupted = False
        if self._log is None:
            self._pump = threading.Thread(target=self._prefix_output, daemon=True)
            self._pump.start()

    def _prefix_output(self):
        for line in iter(self.proc.stdout.readline, b''):
            sys.stdout.write(f'[{self.label}] {line.decode(errors="replace")}')
            sys.stdout.flush()

    @property
    def returncode(self) -> Optional[int]:
        return self.proc.poll()

    def output(self) -> str:
        if self.log_path and os.path.exists(self.log_path):
            if self._log:
                self._log.flush()
            with open(self.log_path, 'rb') as f:
                return f.read().decode(errors='replace')
        return ''

    def interrupt(self):
        """Send SIGINT once (a second SIGINT during a node's teardown would abort it)."""
        if self.proc.poll() is None and not self._interrupted:
            self._interrupted = True
            try:
                self.proc.send_signal(signal.SIGINT)
            except ProcessLookupError:
                pass

    def stop(self, timeout_s: float = 10.0) -> int:
        """Ask the process to stop (SIGINT), escalate if it does not; return its exit code."""
        self.interrupt()
        for sig, wait_s in ((None, timeout_s), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            if self.proc.poll() is not None:
                break
            try:
                if sig is not None:
                    self.proc.send_signal(sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(wait_s)
            except subprocess.TimeoutExpired:
                continue
        code = self.proc.wait()
        if self._pump:
            self._pump.join(timeout=2.0)
        if self._log:
            self._log.close()
            self._log = None
        return code


class ProcessGroup:
    """A set of processes that are all ended when the group closes."""

    def __init__(self, env: Optional[Dict[str, str]] = None, log_dir: Optional[str] = None):
        self.env = dict(os.environ)
        if env:
            self.env.update(env)
        self.log_dir = log_dir
        self.procs: List[ManagedProcess] = []
        self.exit_codes: Dict[str, int] = {}

    def start(self, label: str, argv: List[str]) -> ManagedProcess:
        log = os.path.join(self.log_dir, f'{label}.log') if self.log_dir else None
        p = ManagedProcess(label, argv, self.env, log)
        self.procs.append(p)
        return p

    def wait(self, decisive: List[ManagedProcess], poll_s: float = 0.2) -> int:
        """Block until one of `decisive` exits (its code), or all exit (first non-zero), or Ctrl-C (0)."""
        try:
            while True:
                for p in decisive:
                    if p.returncode is not None:
                        return p.returncode
                if all(p.returncode is not None for p in self.procs):
                    return next((p.returncode for p in self.procs if p.returncode), 0)
                time.sleep(poll_s)
        except KeyboardInterrupt:
            return 0

    def stop_all(self) -> Dict[str, int]:
        # Ask all at once (reverse start order: consumers before producers), then reap.
        for p in reversed(self.procs):
            p.interrupt()
        for p in reversed(self.procs):
            self.exit_codes[p.label] = p.stop()
        return self.exit_codes

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop_all()
        return False
