"""srms-query: call the srms nodes' services and parameters, print JSON (no ros2 CLI needed).

Examples::

    srms-query frequencies                                  # ~/get_frequencies (node's parameters)
    srms-query frequencies --set link1.length=7.0           # ~/query_frequencies (one call, node untouched)
    srms-query set configuration.locked='[true,false,true]' # set_parameters_atomically
    srms-query get link1.length query.n_modes               # all parameters without names
    srms-query --node /srms_sim trigger step                # /srms_sim/step (std_srvs/Trigger)
    srms-query --node /srms_sim setbool pause true          # /srms_sim/pause (std_srvs/SetBool)

Exit status: 0 success, 1 the node answered with a failure or rejection, 2 bad
usage or no answer within --timeout.
"""
from __future__ import annotations

import argparse
import difflib
import json
import os
import sys
import time

import yaml

USAGE_ERROR, FAILED = 2, 1
_ARRAY_TYPES = (6, 7, 8, 9)  # rcl_interfaces ParameterType: bool[], integer[], double[], string[]
#: rcl_interfaces/msg/ParameterType values by name (as `ros2 param describe` prints them)
TYPE_NAMES = {0: "not set", 1: "bool", 2: "integer", 3: "double", 4: "string", 5: "byte[]", 6: "bool[]",
              7: "integer[]", 8: "double[]", 9: "string[]"}


class QueryError(Exception):
    pass


def _parse_assignments(items):
    out = []
    for item in items or []:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise QueryError(f"expected NAME=VALUE, got {item!r}")
        try:
            out.append((name.strip(), yaml.safe_load(text)))
        except yaml.YAMLError as e:
            raise QueryError(f"{name}: value {text!r} is not valid YAML ({e})") from None
    return out


class Session:
    """One short-lived client node; every wait has a deadline (no spin_until_future_complete)."""

    def __init__(self, node_name: str, timeout: float):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.rclpy = rclpy
        rclpy.init()
        self.node = rclpy.create_node(f"srms_query_{os.getpid()}")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.target = node_name if node_name.startswith("/") else "/" + node_name
        self.timeout = timeout

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.rclpy.try_shutdown()

    def service(self, srv_type, name: str):
        return self.call(srv_type, name if name.startswith("/") else f"{self.target}/{name}")

    def call(self, srv_type, full_name: str, request=None):
        client = self.node.create_client(srv_type, full_name)
        end = time.monotonic() + self.timeout
        try:
            while not client.service_is_ready():
                if time.monotonic() > end:
                    raise QueryError(f"service {full_name} not available within {self.timeout:g} s "
                                     f"(is the node running, same ROS_DOMAIN_ID / discovery range?)")
                self.executor.spin_once(timeout_sec=0.05)
            fut = client.call_async(request if request is not None else srv_type.Request())
            while not fut.done():
                if time.monotonic() > end:
                    raise QueryError(f"no response from {full_name} within {self.timeout:g} s")
                self.executor.spin_once(timeout_sec=0.05)
            return fut.result()
        finally:
            self.node.destroy_client(client)

    # -- parameters -----------------------------------------------------------------------------
    def parameter_types(self, names):
        from rcl_interfaces.srv import GetParameterTypes
        req = GetParameterTypes.Request(names=list(names))
        return dict(zip(names, self.call(GetParameterTypes, f"{self.target}/get_parameter_types", req).types))

    def parameter_msgs(self, assignments):
        """NAME=VALUE pairs -> rcl_interfaces/msg/Parameter, typed like the node's parameters
        (an integer given for a double parameter is sent as a double)."""
        from rcl_interfaces.msg import ParameterType as T
        from rclpy.parameter import Parameter
        types = self.parameter_types([n for n, _ in assignments])
        msgs = []
        for name, value in assignments:
            t = types.get(name, T.PARAMETER_NOT_SET)
            if t == T.PARAMETER_DOUBLE and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            elif t == T.PARAMETER_DOUBLE_ARRAY and isinstance(value, list) and \
                    all(isinstance(v, int) and not isinstance(v, bool) for v in value):
                value = [float(v) for v in value]
            elif t == T.PARAMETER_STRING and not isinstance(value, str) and value is not None:
                value = str(value)
            try:
                if isinstance(value, list) and not value and t in _ARRAY_TYPES:
                    msgs.append(Parameter(name, Parameter.Type(t), []).to_parameter_msg())
                    continue
                msgs.append(Parameter(name, value=value).to_parameter_msg())
            except (TypeError, ValueError) as e:
                raise QueryError(f"{name}: cannot send {value!r} as a ROS parameter ({e})") from None
        return msgs

    def get(self, names):
        from rcl_interfaces.srv import GetParameters, ListParameters
        from rclpy.parameter import parameter_value_to_python
        if not names:
            res = self.call(ListParameters, f"{self.target}/list_parameters", ListParameters.Request())
            names = sorted(res.result.names)
        def fetch(batch):
            req = GetParameters.Request(names=list(batch))
            return self.call(GetParameters, f"{self.target}/get_parameters", req).values

        values = fetch(names)
        if len(values) != len(names):  # the service answers nothing if any name is undeclared
            values = [(fetch([n]) or [None])[0] for n in names]
        out, missing = {}, []
        for n, v in zip(names, values):
            if v is None:
                missing.append(n)
                continue
            py = parameter_value_to_python(v)
            out[n] = list(py) if hasattr(py, "__len__") and not isinstance(py, str) else py
        return out, missing

    def set(self, assignments):
        from rcl_interfaces.msg import ParameterType as T
        from rcl_interfaces.srv import SetParametersAtomically
        types = self.parameter_types([n for n, _ in assignments])
        undeclared = [n for n, _ in assignments if types.get(n, T.PARAMETER_NOT_SET) == T.PARAMETER_NOT_SET]
        if undeclared:
            return {"successful": False, "reason": f"not declared on {self.target}: "
                                                     f"{', '.join(self._did_you_mean(n) for n in undeclared)}"}
        req = SetParametersAtomically.Request(parameters=self.parameter_msgs(assignments))
        res = self.call(SetParametersAtomically, f"{self.target}/set_parameters_atomically", req).result
        return {"successful": res.successful, "reason": res.reason}

    def _did_you_mean(self, name: str) -> str:
        """``name``, followed by the closest declared parameter names, if any."""
        from rcl_interfaces.srv import ListParameters
        res = self.call(ListParameters, f"{self.target}/list_parameters", ListParameters.Request())
        close = difflib.get_close_matches(name, res.result.names, n=3, cutoff=0.6)
        return f"{name} (did you mean {' or '.join(close)}?)" if close else name

    def describe(self, names):
        """(descriptors by name, names not declared). Ranges: [from, to], an unbounded end null."""
        from rcl_interfaces.srv import DescribeParameters

        def fetch(batch):
            return self.call(DescribeParameters, f"{self.target}/describe_parameters",
                             DescribeParameters.Request(names=list(batch))).descriptors

        descriptors = fetch(names)
        if len(descriptors) != len(names):  # the service answers nothing if any name is undeclared
            descriptors = [d for n in names for d in fetch([n])]
        out = {}
        for d in descriptors:
            entry = {"type": TYPE_NAMES.get(d.type, str(d.type)), "description": d.description,
                     "additional_constraints": d.additional_constraints, "read_only": d.read_only}
            if d.floating_point_range:
                entry["range"] = [d.floating_point_range[0].from_value, d.floating_point_range[0].to_value]
            if d.integer_range:
                entry["range"] = [d.integer_range[0].from_value, d.integer_range[0].to_value]
            out[d.name] = entry
        return out, [n for n in names if n not in out]


def _report(session, kind, assignments):
    from std_srvs.srv import Trigger
    if not assignments:
        res = session.service(Trigger, f"get_{kind}")
        return res.success, res.message
    from rcl_interfaces.srv import SetParametersAtomically
    req = SetParametersAtomically.Request(parameters=session.parameter_msgs(assignments))
    res = session.call(SetParametersAtomically, f"{session.target}/query_{kind}", req).result
    return res.successful, res.reason


def _version() -> str:
    try:
        from importlib import metadata
        return metadata.version("srms_modal_ros")
    except Exception:  # noqa: BLE001 -- not installed as a distribution (colcon's symlink install)
        from srms_core import __version__
        return __version__


def _add_common(parser, defaults: bool) -> None:
    """--node, --timeout, --compact: before or after the subcommand (after it, a value given
    overrides the one before; not given, it leaves the one before)."""
    keep = {} if defaults else {"default": argparse.SUPPRESS}
    parser.add_argument("--node", help="target node (default /srms_modal)", **({"default": "/srms_modal"} | keep))
    parser.add_argument("--timeout", type=float, help="seconds to wait for the node (default 10)",
                        **({"default": 10.0} | keep))
    parser.add_argument("--compact", action="store_true", help="one-line JSON", **keep)


def build_parser():
    p = argparse.ArgumentParser(prog="srms-query", description=__doc__.splitlines()[0],
                                epilog="Exit status: 0 success, 1 failure/rejection, 2 usage or timeout.")
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    _add_common(p, defaults=True)
    common = argparse.ArgumentParser(add_help=False)
    _add_common(common, defaults=False)
    sub = p.add_subparsers(dest="command", required=True)
    for kind in ("frequencies", "modes", "table1"):
        s = sub.add_parser(kind, parents=[common],
                           help=f"the {kind} report (~/get_{kind}, or ~/query_{kind} with --set)")
        s.add_argument("--set", action="append", metavar="NAME=VALUE",
                       help="override a parameter for this call only (repeatable; the node is not changed)")
    s = sub.add_parser("get", parents=[common], help="get parameters (all when no NAME)")
    s.add_argument("names", nargs="*")
    s = sub.add_parser("set", parents=[common], help="set parameters atomically (all or none)")
    s.add_argument("assignments", nargs="+", metavar="NAME=VALUE", help="VALUE in YAML: 7.0, '[1.0,2,3]', true")
    s = sub.add_parser("describe", parents=[common], help="parameter descriptors (description, unit, range)")
    s.add_argument("names", nargs="+")
    s = sub.add_parser("trigger", parents=[common],
                       help="call a std_srvs/Trigger service of the node (e.g. reset, step)")
    s.add_argument("service")
    s = sub.add_parser("setbool", parents=[common],
                       help="call a std_srvs/SetBool service of the node (e.g. pause true)")
    s.add_argument("service")
    s.add_argument("value", choices=("true", "false"))
    return p


def run(args) -> tuple[int, object]:
    session = Session(args.node, args.timeout)
    try:
        if args.command in ("frequencies", "modes", "table1"):
            ok, text = _report(session, args.command, _parse_assignments(args.set))
            if not ok:
                return FAILED, text
            return 0, json.loads(text)
        if args.command == "get":
            values, missing = session.get(args.names)
            if missing:
                print(f"srms-query: not declared on {session.target}: {', '.join(missing)}", file=sys.stderr)
            return (FAILED if missing else 0), values
        if args.command == "set":
            res = session.set(_parse_assignments(args.assignments))
            return (0 if res["successful"] else FAILED), res
        if args.command == "describe":
            described, missing = session.describe(args.names)
            if missing:
                print(f"srms-query: not declared on {session.target}: {', '.join(missing)}", file=sys.stderr)
            return (FAILED if missing else 0), described
        if args.command == "trigger":
            from std_srvs.srv import Trigger
            res = session.service(Trigger, args.service)
            body = res.message
            try:
                body = json.loads(body)
            except ValueError:
                pass
            return (0 if res.success else FAILED), {"success": res.success, "message": body}
        if args.command == "setbool":
            from std_srvs.srv import SetBool
            res = session.call(SetBool, args.service if args.service.startswith("/") else
                               f"{session.target}/{args.service}", SetBool.Request(data=args.value == "true"))
            return (0 if res.success else FAILED), {"success": res.success, "message": res.message}
        raise QueryError(f"unknown command {args.command!r}")
    finally:
        session.close()


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code, out = run(args)
    except QueryError as e:
        print(f"srms-query: error: {e}", file=sys.stderr)
        return USAGE_ERROR
    except KeyboardInterrupt:
        return 130
    if isinstance(out, str):  # a failure reason from the node
        print(f"srms-query: {args.command} failed: {out}", file=sys.stderr)
        return code
    from srms_core.api import json_safe
    try:  # JSON has no Infinity / NaN: unbounded ranges and non-finite values print as null
        print(json.dumps(json_safe(out), indent=None if args.compact else 1, allow_nan=False), flush=True)
    except BrokenPipeError:  # `srms-query ... | head`: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    return code


if __name__ == "__main__":
    sys.exit(main())
