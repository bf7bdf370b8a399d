"""No ``Any`` across the library boundary: the public functions, methods and dataclass fields of
nav/, io/, params/ and flows/ carry real types (mypy --strict checks the bodies; this checks that
what others call is not typed away). ``make check`` runs mypy --strict over the whole package.

Allowed, with the reason: the decoders' ``decode(message)`` and ``parse_frame`` take and give the
protocol libraries' message objects (pyubx2, pyrtcm, pynmeagps ship no types).
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import re

import insgps_ros

LIBRARY = ("insgps_ros.nav", "insgps_ros.io", "insgps_ros.params", "insgps_ros.flows")
ALLOWED = {
    "insgps_ros.io.receivers.ubx.UbxDecoder.decode",
    "insgps_ros.io.receivers.rtcm3.RtcmDecoder.decode",
    "insgps_ros.io.receivers.nmea.NmeaDecoder.decode",
    "insgps_ros.io.receivers.stream.parse_frame",
    "insgps_ros.io.receivers.stream.Frame.message",
    "insgps_ros.io.receivers.stream.Frame.__init__",
    # a pyserial port (pyserial ships no types)
    "insgps_ros.io.timing.dcd.DcdPps.__init__",
    # a message of a bag: rosbags builds its dataclasses at run time from the bag's definitions
    "insgps_ros.io.bags.reader.Bag.deserialize",
}
ANY = re.compile(r"\bAny\b")


def _public_annotations() -> dict[str, str]:
    out: dict[str, str] = {}
    names = [m.name for m in pkgutil.walk_packages(insgps_ros.__path__, "insgps_ros.")
             if m.name.startswith(LIBRARY)]
    for name in names:
        module = importlib.import_module(name)
        for attr, obj in vars(module).items():
            if attr.startswith("_") or getattr(obj, "__module__", None) != name:
                continue
            if inspect.isfunction(obj):
                out[f"{name}.{attr}"] = str(getattr(obj, "__annotations__", {}))
            elif inspect.isclass(obj):
                if dataclasses.is_dataclass(obj):
                    for f in dataclasses.fields(obj):
                        if not f.name.startswith("_"):
                            out[f"{name}.{attr}.{f.name}"] = str(f.type)
                for meth_name, meth in vars(obj).items():
                    public = not meth_name.startswith("_") or meth_name == "__init__"
                    if inspect.isfunction(meth) and public:
                        out[f"{name}.{attr}.{meth_name}"] = str(getattr(meth, "__annotations__", {}))
    return out


def test_no_any_in_public_signatures() -> None:
    found = sorted(k for k, v in _public_annotations().items() if ANY.search(v) and k not in ALLOWED)
    assert found == [], "Any across the library boundary:\n" + "\n".join(found)


def test_the_check_sees_the_library() -> None:
    seen = _public_annotations()
    assert len(seen) > 500
    assert "insgps_ros.flows.ins.free_inertial" in seen and "insgps_ros.params.spec.load_node" in seen
