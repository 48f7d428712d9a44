"""The ``ros2`` daemon: a long-lived hidden participant whose graph cache the list verbs read.

As ros2cli's daemon (``ros2cli.daemon``, an XML-RPC server on 127.0.0.1), one daemon serves one
DDS graph. Here it listens on a Unix socket in a directory only its user can enter, named after
everything that decides which graph a participant joins (:data:`DISCOVERY_ENVIRONMENT`): a
command run with another ``ROS_DOMAIN_ID`` or another discovery set-up never reaches it.

Protocol: one JSON object per line. A request ``{"method": NAME, "args": [...]}`` is answered
by ``{"result": ...}`` or ``{"error": TEXT}``; a connection may carry many requests. The one
exception is ``subscribe`` (topic, type ``pkg/msg/Name``, QoS choices as ``ros2 topic echo``
takes them): the daemon's node subscribes, answers ``{"result": true}``, sends ros2cli's QoS
fall-back warnings as ``{"warning": TEXT}`` and from then on sends every message as ``{"msg":
CDR bytes in base64}`` (and a lost-message event as ``{"lost":
[total_count_change, total_count]}``) until the client closes the connection, which ends the
subscription: ``ros2 topic echo`` through the daemon.
The methods are rclpy's graph queries (:data:`GRAPH_METHODS`), ``status`` and ``shutdown``, and
``call_service`` (service name, type ``pkg/srv/Name``, the request's CDR bytes in base64, a
timeout in seconds -> the response's CDR bytes in base64): a verb's service call made by the
daemon's node, which knows the graph already, so that the command itself needs no DDS
participant (``ros2 param``; a participant of a command's own takes seconds to discover the
graph here and makes every node of the graph discover it in turn). The daemon's node is
spun by an executor thread for the responses; clients are kept for the next call
(:data:`MAX_CLIENTS`).

    python -m bb_ros2cli.daemon --fd N --key KEY   # started by spawn(), not by hand
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import hashlib
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import uuid

# Everything that decides which DDS graph a participant joins (or how it discovers it).
DISCOVERY_ENVIRONMENT = (
    'ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_STATIC_PEERS', 'ROS_LOCALHOST_ONLY',
    'RMW_IMPLEMENTATION', 'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE',
    'RMW_FASTRTPS_USE_QOS_FROM_XML', 'ROS_DISCOVERY_SERVER', 'ROS_SUPER_CLIENT',
    'FASTDDS_BUILTIN_TRANSPORTS', 'CYCLONEDDS_URI', 'ZENOH_ROUTER_CONFIG_URI',
    'ZENOH_SESSION_CONFIG_URI', 'ROS_SECURITY_ENABLE', 'ROS_SECURITY_STRATEGY',
    'ROS_SECURITY_KEYSTORE', 'ROS_SECURITY_ENCLAVE_OVERRIDE',
)
# How long a fresh participant is given to discover a named target (node, topic) before a
# command says it is missing. Fast DDS usually discovers a local participant within 0.1 s, but
# on a loaded machine it can take a few seconds (its announcement period after the initial
# burst is 3 s).
DEFAULT_DISCOVERY_WAIT = 5.0
STREAM_QUEUE = 1000   # messages a subscribe stream holds for a client that reads slowly


def discovery_wait(env=None) -> float:
    """``BB_ROS2CLI_DISCOVERY_WAIT`` (seconds), else :data:`DEFAULT_DISCOVERY_WAIT`."""
    env = os.environ if env is None else env
    try:
        return float(env.get('BB_ROS2CLI_DISCOVERY_WAIT', DEFAULT_DISCOVERY_WAIT))
    except ValueError:
        return DEFAULT_DISCOVERY_WAIT


# ros2cli's daemon shuts down after two hours without a request.
DEFAULT_IDLE_TIMEOUT = 2 * 60 * 60
REQUEST_TIMEOUT = 10.0
NODE_NAME_PREFIX = '_ros2cli_daemon'

MAX_CLIENTS = 64   # service clients the daemon keeps for the next call (beyond: one per call)

# rclpy Node methods (and rclpy.action functions) the daemon answers, as in ros2cli's daemon.
GRAPH_METHODS = (
    'get_node_names_and_namespaces', 'get_node_names_and_namespaces_with_enclaves',
    'get_topic_names_and_types', 'get_service_names_and_types', 'get_action_names_and_types',
    'get_publisher_names_and_types_by_node', 'get_subscriber_names_and_types_by_node',
    'get_service_names_and_types_by_node', 'get_client_names_and_types_by_node',
    'get_action_server_names_and_types_by_node', 'get_action_client_names_and_types_by_node',
    'count_publishers', 'count_subscribers', 'count_clients', 'count_services',
)


# ---------------------------------------------------------------------------------------------
# Which daemon: the key of a graph and the socket it is served on
# ---------------------------------------------------------------------------------------------

def domain_id(env=None) -> int:
    env = os.environ if env is None else env
    return int(env.get('ROS_DOMAIN_ID') or 0)


def daemon_key(env=None) -> str:
    """``d<domain>-<digest of the discovery environment>``: equal keys, same graph."""
    env = os.environ if env is None else env
    settings = {name: env.get(name, '') for name in DISCOVERY_ENVIRONMENT}
    digest = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:16]
    return f'd{domain_id(env)}-{digest}'


def runtime_dir(env=None) -> str:
    """A directory of this user's only (mode 0700): ``$XDG_RUNTIME_DIR`` or the temp dir."""
    env = os.environ if env is None else env
    base = env.get('XDG_RUNTIME_DIR') or tempfile.gettempdir()
    path = os.path.join(base, f'bb_ros2cli-{os.getuid()}')
    os.makedirs(path, mode=0o700, exist_ok=True)
    st = os.stat(path)
    if st.st_uid != os.getuid() or st.st_mode & 0o077:
        raise RuntimeError(f'{path} must belong to this user and be closed to others (0700)')
    return path


def socket_path(env=None) -> str:
    return os.path.join(runtime_dir(env), f'daemon-{daemon_key(env)}.sock')


# ---------------------------------------------------------------------------------------------
# Client side
# ---------------------------------------------------------------------------------------------

class DaemonError(RuntimeError):
    """The daemon answered a request with an error."""


class DaemonClient:
    """A connection to a running daemon; :meth:`call` runs one method there."""

    def __init__(self, sock: socket.socket):
        self._sock = sock
        self._reader = sock.makefile('rb')

    def call(self, method: str, *args):
        line = json.dumps({'method': method, 'args': list(args)}).encode() + b'\n'
        try:
            self._sock.sendall(line)
            reply = self._reader.readline()
        except OSError as e:
            raise ConnectionError(f'lost the ros2 daemon: {e}') from e
        if not reply:
            raise ConnectionError('the ros2 daemon closed the connection')
        answer = json.loads(reply)
        if 'error' in answer:
            raise DaemonError(answer['error'])
        return answer['result']

    def stream(self, method: str, *args, timeout: float = 0.2):
        """Send one streaming request (``subscribe``); yields each item after its ``result``
        (a dict), or None when ``timeout`` seconds passed without one (so that the caller can
        check its own deadline). DaemonError if the daemon refused it, ConnectionError when
        it goes away. The lines are read by a thread of their own (a file object of a socket
        must not time out)."""
        import queue
        self.call(method, *args)
        self._sock.settimeout(None)
        items: queue.Queue = queue.Queue()

        def read() -> None:
            try:
                for line in self._reader:
                    items.put(json.loads(line))
            except (OSError, ValueError):
                pass
            items.put(ConnectionError('the ros2 daemon closed the connection'))

        threading.Thread(target=read, name='daemon-stream', daemon=True).start()
        while True:
            try:
                item = items.get(timeout=timeout)
            except queue.Empty:
                yield None
                continue
            if isinstance(item, Exception):
                raise item
            yield item

    def close(self) -> None:
        with contextlib.suppress(OSError):
            # first wake a stream's reader thread, blocked in a read that holds the file's lock
            self._sock.shutdown(socket.SHUT_RDWR)
        with contextlib.suppress(OSError):
            self._reader.close()
            self._sock.close()

    def __enter__(self) -> 'DaemonClient':
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def connect(env=None, timeout: float = REQUEST_TIMEOUT) -> DaemonClient | None:
    """A client of the daemon of this environment's graph, or None when none is running."""
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.settimeout(timeout)
    try:
        sock.connect(socket_path(env))
        client = DaemonClient(sock)
        client.call('status')  # also waits out a daemon that is still starting
        return client
    except (OSError, ValueError, DaemonError):
        sock.close()
        return None


def status(env=None) -> dict | None:
    """The daemon's status (pid, key, node, age_s, settle_s, requests), or None if not running."""
    client = connect(env)
    if client is None:
        return None
    with client:
        return client.call('status')


def is_running(env=None) -> bool:
    return status(env) is not None


@contextlib.contextmanager
def _spawn_lock(env):
    with open(socket_path(env) + '.lock', 'a+') as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def spawn(env=None, *, timeout: float | None = None, debug: bool = False,
          idle_timeout: float | None = None) -> bool:
    """Start the daemon of this environment's graph unless it runs: True if it was started.

    The listening socket is bound here, under a lock, and handed to the daemon process, so two
    commands starting at once make one daemon, and a client that connects before the daemon is
    ready waits in the socket's backlog instead of finding nothing. ``timeout``: wait that long
    for the daemon to answer (RuntimeError if it does not); None returns at once.
    ``idle_timeout``: the daemon exits after that many seconds without a graph query (default
    ``BB_ROS2CLI_DAEMON_TIMEOUT``, else two hours as ros2cli's).
    """
    env = dict(os.environ if env is None else env)
    path = socket_path(env)
    with _spawn_lock(env):
        if is_running(env):
            return False
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)  # left by a daemon that was killed
        listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            listener.bind(path)
            listener.listen(64)
            cmd = [sys.executable, '-m', 'bb_ros2cli.daemon', '--fd', str(listener.fileno()),
                   '--key', daemon_key(env), '--settle', str(discovery_wait(env))]
            if idle_timeout is None and env.get('BB_ROS2CLI_DAEMON_TIMEOUT'):
                idle_timeout = float(env['BB_ROS2CLI_DAEMON_TIMEOUT'])
            if idle_timeout is not None:
                cmd += ['--timeout', str(idle_timeout)]
            output = None if debug else subprocess.DEVNULL
            process = subprocess.Popen(
                cmd, env=env, stdin=subprocess.DEVNULL, stdout=output, stderr=output,
                pass_fds=(listener.fileno(),), start_new_session=not debug, cwd='/')
        finally:
            listener.close()
    if timeout is not None:
        deadline = time.monotonic() + timeout
        while not is_running(env):
            if process.poll() is not None:
                raise RuntimeError(f'Daemon process died with returncode {process.returncode}')
            if time.monotonic() > deadline:
                process.terminate()
                raise RuntimeError('Timed out waiting for daemon to become ready')
            time.sleep(0.05)
    elif process.poll() is not None:
        raise RuntimeError(f'Daemon process died with returncode {process.returncode}')
    return True


def shutdown(env=None, timeout: float = 10.0) -> bool:
    """Stop the daemon of this environment's graph: True if one was running (and is gone)."""
    client = connect(env)
    if client is None:
        return False
    with client:
        pid = client.call('status')['pid']
        with contextlib.suppress(ConnectionError):
            client.call('shutdown')
    deadline = time.monotonic() + timeout
    while process_alive(pid) or is_running(env):
        if time.monotonic() > deadline:
            raise RuntimeError('Timed out waiting for daemon to shutdown')
        time.sleep(0.05)
    return True


def process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # A zombie (our own child, not yet reaped) has exited.
    with contextlib.suppress(OSError):
        with open(f'/proc/{pid}/stat', encoding='ascii') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    return True


# ---------------------------------------------------------------------------------------------
# ``ros2 daemon start|stop|status`` (ros2cli's texts)
# ---------------------------------------------------------------------------------------------

def add_arguments(subparsers) -> None:
    p = subparsers.add_parser('start', help="Start the daemon if it isn't running")
    p.add_argument('--debug', '-d', action='store_true', help='Print debug messages')
    p.set_defaults(verb_main=start_main)
    p = subparsers.add_parser('status', help='Output the status of the daemon')
    p.set_defaults(verb_main=status_main)
    p = subparsers.add_parser('stop', help='Stop the daemon if it is running')
    p.set_defaults(verb_main=stop_main)


def start_main(args):
    if spawn(timeout=10.0, debug=args.debug):
        print('The daemon has been started')
    else:
        print('The daemon is already running')
    return 0


def status_main(args):
    print('The daemon is running' if is_running() else 'The daemon is not running')
    return 0


def stop_main(args):
    print('The daemon has been stopped' if shutdown(timeout=10.0) else 'The daemon is not running')
    return 0


# ---------------------------------------------------------------------------------------------
# Daemon side
# ---------------------------------------------------------------------------------------------

def _plain(value):
    """JSON-friendly graph query results (tuples of names and type lists)."""
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


class GraphServer:
    """Answers graph queries from one rclpy node over a listening Unix socket."""

    def __init__(self, node, listener: socket.socket, key: str, idle_timeout: float,
                 settle: float):
        import rclpy.action
        self._node = node
        self._listener = listener
        self._key = key
        self._idle_timeout = idle_timeout
        self._settle = settle
        self._lock = threading.Lock()
        self._started = time.monotonic()
        self._last_request = self._started
        self._requests = 0
        self._stop = threading.Event()
        self._clients: dict = {}
        self._clients_lock = threading.Lock()
        self._service_calls = 0
        self._streams = 0
        self._methods = {name: getattr(node, name) for name in GRAPH_METHODS
                         if hasattr(node, name)}
        self._methods['get_action_names_and_types'] = (
            lambda: rclpy.action.get_action_names_and_types(node))
        self._methods['get_action_server_names_and_types_by_node'] = (
            lambda name, ns: rclpy.action.get_action_server_names_and_types_by_node(
                node, name, ns))
        self._methods['get_action_client_names_and_types_by_node'] = (
            lambda name, ns: rclpy.action.get_action_client_names_and_types_by_node(
                node, name, ns))

    def stop(self) -> None:
        self._stop.set()

    def stopped(self) -> bool:
        return self._stop.is_set()

    def _status(self) -> dict:
        return {'pid': os.getpid(), 'key': self._key, 'node': self._node.get_name(),
                'age_s': time.monotonic() - self._started, 'settle_s': self._settle,
                'requests': self._requests, 'service_calls': self._service_calls,
                'streams': self._streams}

    def _call_service(self, service: str, type_name: str, request_b64: str,
                      timeout: float) -> str:
        """``call_service`` (module docstring); RuntimeError with ros2cli's texts."""
        import base64
        from rclpy.serialization import deserialize_message, serialize_message
        srv = service_class(type_name)
        request = deserialize_message(base64.b64decode(request_b64), srv.Request)
        key = (service, type_name)
        with self._clients_lock:
            client = self._clients.get(key)
            keep = client is not None or len(self._clients) < MAX_CLIENTS
            if client is None:
                client = self._node.create_client(srv, service)
                if keep:
                    self._clients[key] = client
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise RuntimeError('Wait for service timed out')
            done = threading.Event()
            future = client.call_async(request)
            future.add_done_callback(lambda _: done.set())
            if not done.wait(timeout):
                future.cancel()
                raise RuntimeError('Timed out waiting for the response')
            response = future.result()
            if response is None:
                raise RuntimeError(f'Exception while calling service {service}: '
                                   f'{future.exception()}')
            with self._lock:
                self._service_calls += 1
            return base64.b64encode(serialize_message(response)).decode('ascii')
        finally:
            if not keep:
                self._node.destroy_client(client)

    def _stream(self, conn: socket.socket, topic: str, type_name: str, qos_args: dict) -> None:
        """``subscribe`` (module docstring): forward ``topic`` to ``conn`` until it closes."""
        import base64
        import queue
        import types
        from rclpy.event_handler import SubscriptionEventCallbacks
        from bb_ros2cli import topic as topic_verbs
        msg_class = topic_verbs._msgconv().get_message(type_name)
        warnings: list[str] = []
        qos = topic_verbs.choose_qos(self._node, topic, types.SimpleNamespace(**qos_args),
                                     warn=warnings.append)
        out: queue.Queue = queue.Queue(maxsize=STREAM_QUEUE)

        def forward(item) -> None:
            with contextlib.suppress(queue.Full):   # a client that does not read loses them
                out.put_nowait(item)

        events = SubscriptionEventCallbacks(message_lost=lambda st: forward(
            {'lost': [st.total_count_change, st.total_count]}))
        try:
            sub = self._node.create_subscription(
                msg_class, topic, lambda raw: forward({'msg': raw}), qos, raw=True,
                event_callbacks=events)
        except Exception:  # noqa: BLE001 - UnsupportedEventTypeError: without the event
            sub = self._node.create_subscription(
                msg_class, topic, lambda raw: forward({'msg': raw}), qos, raw=True)
        with self._lock:
            self._streams += 1
        try:
            conn.sendall(json.dumps({'result': True}).encode() + b'\n')
            for text in warnings:                  # printed by the command, as ros2cli does
                conn.sendall(json.dumps({'warning': text}).encode() + b'\n')
            while not self._stop.is_set():
                try:
                    item = out.get(timeout=0.2)
                except queue.Empty:
                    if _closed(conn):          # the client went while nothing was sent
                        return
                    continue
                if 'msg' in item:
                    item = {'msg': base64.b64encode(item['msg']).decode('ascii')}
                self._last_request = time.monotonic()
                conn.sendall(json.dumps(item).encode() + b'\n')
        except OSError:
            pass                                # the client went: the stream ends
        finally:
            self._node.destroy_subscription(sub)

    def _answer(self, request: dict) -> dict:
        method, args = request.get('method'), request.get('args', [])
        if method == 'status':
            return {'result': self._status()}
        if method == 'shutdown':
            self.stop()
            return {'result': True}
        if method == 'call_service':
            self._last_request = time.monotonic()
            try:
                return {'result': self._call_service(*args)}
            except RuntimeError as e:
                return {'error': str(e)}
            except Exception as e:  # noqa: BLE001 - reported to the client
                return {'error': f'{type(e).__name__}: {e}'}
        fn = self._methods.get(method)
        if fn is None:
            return {'error': f'unknown method {method!r}'}
        with self._lock:
            self._requests += 1
            self._last_request = time.monotonic()
            try:
                return {'result': _plain(fn(*args))}
            except Exception as e:  # noqa: BLE001 - reported to the client
                return {'error': f'{type(e).__name__}: {e}'}

    def _serve_connection(self, conn: socket.socket) -> None:
        with conn, conn.makefile('rb') as reader:
            conn.settimeout(REQUEST_TIMEOUT)
            try:
                for line in reader:
                    try:
                        request = json.loads(line)
                        if request.get('method') == 'subscribe':
                            self._last_request = time.monotonic()
                            conn.settimeout(None)
                            try:
                                self._stream(conn, *request.get('args', []))
                                return
                            except Exception as e:  # noqa: BLE001 - reported to the client
                                answer = {'error': f'{type(e).__name__}: {e}'}
                        else:
                            answer = self._answer(request)
                    except ValueError as e:
                        answer = {'error': f'bad request: {e}'}
                    conn.sendall(json.dumps(answer).encode() + b'\n')
                    if self._stop.is_set():
                        return
            except OSError:
                return

    def serve_forever(self) -> None:
        self._listener.settimeout(0.2)
        while not self._stop.is_set():
            if time.monotonic() - self._last_request > self._idle_timeout:
                print('Shutdown due to timeout', flush=True)
                break
            try:
                conn, _ = self._listener.accept()
            except socket.timeout:
                continue
            except OSError:
                if self._stop.is_set():
                    break
                raise
            conn.setblocking(True)
            threading.Thread(target=self._serve_connection, args=(conn,), daemon=True).start()


def service_class(type_name: str):
    """The service class of ``pkg/srv/Name``."""
    import importlib
    pkg, kind, name = type_name.split('/')
    if kind != 'srv':
        raise ValueError(f'not a service type: {type_name!r}')
    return getattr(importlib.import_module(f'{pkg}.srv'), name)


def interface_type_name(cls, kind: str) -> str:
    """``pkg/KIND/Name`` of an interface class (``rcl_interfaces.srv.GetParameters``, kind
    ``srv``; ``std_msgs.msg.Float64``, kind ``msg``)."""
    return f"{cls.__module__.split('.')[0]}/{kind}/{cls.__name__}"


def service_type_name(srv_class) -> str:
    """``pkg/srv/Name`` of a service class."""
    return interface_type_name(srv_class, 'srv')


def _closed(conn: socket.socket) -> bool:
    """Whether the peer of ``conn`` closed it (a stream's client sends nothing after its
    request, so anything readable is the end of the connection)."""
    import select
    if not select.select([conn], [], [], 0)[0]:
        return False
    try:
        return conn.recv(1, socket.MSG_PEEK) == b''
    except OSError:
        return True


def _unlink_if_ours(path: str, inode: int) -> None:
    """Remove the socket file unless another daemon has bound a new one there since."""
    with contextlib.suppress(OSError):
        if os.stat(path).st_ino == inode:
            os.unlink(path)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description='balancebot ros2 daemon (started by spawn())')
    parser.add_argument('--fd', type=int, required=True, help='the bound listening socket')
    parser.add_argument('--key', required=True, help='daemon_key() of the spawning command')
    parser.add_argument('--settle', type=float, default=DEFAULT_DISCOVERY_WAIT,
                        help='seconds after start after which the graph cache is trusted to be '
                             'complete (a named target missing then is reported at once)')
    parser.add_argument('--timeout', type=float, default=DEFAULT_IDLE_TIMEOUT,
                        help='shut down after this many seconds without a request')
    args = parser.parse_args(argv)
    listener = socket.socket(fileno=args.fd)
    path = listener.getsockname()
    inode = os.stat(path).st_ino  # the file the spawner bound for us
    if args.key != daemon_key():
        print(f'environment mismatch: key {daemon_key()} != {args.key}', file=sys.stderr)
        return 1
    from bb_ros2cli import priority
    if os.getsid(0) == os.getpid() and priority.sessions_wanted():  # not --debug
        priority.lower_session_group(os.nice(0))    # as low as the command that started it

    import rclpy
    from rclpy.parameter import Parameter
    rclpy.init(args=[])
    node = rclpy.create_node(
        f'{NODE_NAME_PREFIX}_{domain_id()}_{uuid.uuid4().hex}', start_parameter_services=False,
        parameter_overrides=[Parameter('start_type_description_service', value=False)],
        automatically_declare_parameters_from_overrides=True)
    server = GraphServer(node, listener, args.key, args.timeout, args.settle)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: server.stop())
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def spin() -> None:      # the service clients' responses (graph queries need no spin)
        while not server.stopped() and rclpy.ok():
            executor.spin_once(timeout_sec=0.2)

    spinner = threading.Thread(target=spin, name='daemon-spin', daemon=True)
    spinner.start()
    print(f'Serving on {path} (key {args.key}, pid {os.getpid()})', flush=True)
    try:
        server.serve_forever()
    finally:
        server.stop()
        spinner.join(timeout=2.0)
        _unlink_if_ours(path, inode)
        listener.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
