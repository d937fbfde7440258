"""Misuse one FMU through raw FMI calls and print what each call returned, as JSON (tests only).

Run as `python hostile_calls.py FMU`, in a process of its own: a call that crashes the host ends
that process, and the test sees its exit code. Each case prints {"case": [status, ...]} (None
for a NULL instance) and the messages logged during it.
"""

import ctypes
import json
import math
import shutil
import sys

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Real

WRAPAROUND = [2 ** 32 - 1, 2 ** 32 - 58, 2 ** 31]  # arrive in Python as -1, -58, -2**31


class Host:
    """One FMU library loaded by fmpy, its raw functions with argument types."""

    def __init__(self, path: str) -> None:
        self.md = read_model_description(path)
        self.unzip_dir = str(extract(path))
        self.messages: list[tuple[int, str]] = []

        def log(_env, _name, status, _category, message):
            self.messages.append((status, message.decode("utf-8", "replace")))

        self.logger = fmi2CallbackLoggerTYPE(log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self.logger
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier)
        self.dll = self.fmu.dll
        self.dll.fmi2Instantiate.restype = ctypes.c_void_p
        self.dll.fmi2FreeInstance.argtypes = [ctypes.c_void_p]
        self.resources = self.unzip_dir.rstrip("/") + "/resources"
        self.uri = ("file://" + self.resources).encode()
        self.reals = [v.valueReference for v in self.md.modelVariables if v.type == "Real"]
        self.integers = [v.valueReference for v in self.md.modelVariables
                         if v.type == "Integer"]

    def instantiate(self, name=b"hostile", kind=1, guid=None, uri=None, callbacks=True):
        guid = self.md.guid.encode() if guid is None else guid
        uri = self.uri if uri is None else uri
        functions = ctypes.byref(self.callbacks) if callbacks is True else callbacks
        return self.dll.fmi2Instantiate(name, kind, guid, uri, functions, 0, 1)

    def call(self, function: str, c, *args) -> int:
        return getattr(self.dll, function)(ctypes.c_void_p(c), *args)

    def initialized(self):
        c = self.instantiate()
        self.call("fmi2SetupExperiment", c, 0, 0.0, 0.0, 0, 0.0)
        self.call("fmi2EnterInitializationMode", c)
        self.call("fmi2ExitInitializationMode", c)
        return c


def refs(*vrs):
    return (ctypes.c_uint * len(vrs))(*vrs), len(vrs)


def cases(host: Host):
    """(name, function returning the list of statuses) for every misuse."""
    real = host.reals[0]

    def wraparound():
        c = host.initialized()
        out = []
        for vr in WRAPAROUND:
            array, n = refs(vr)
            values = (fmi2Real * 1)()
            out += [host.call("fmi2GetReal", c, array, n, values),
                    host.call("fmi2SetReal", c, array, n, values),
                    host.call("fmi2GetInteger", c, array, n, (ctypes.c_int * 1)()),
                    host.call("fmi2SetInteger", c, array, n, (ctypes.c_int * 1)())]
        array, n = refs(real)
        out.append(host.call("fmi2GetReal", c, array, n, (fmi2Real * 1)()))  # still alive
        host.dll.fmi2FreeInstance(c)
        return out

    def bad_state_bytes():
        c = host.initialized()
        state = ctypes.c_void_p()
        out = []
        for data in (b"garbage", b"", b"\xff\xfe", b"[" * 100000, b'{"values": 1}',
                     b'{"invalid": "x"}'):
            out.append(host.call("fmi2DeSerializeFMUstate", c,
                                 ctypes.create_string_buffer(data, len(data)), len(data),
                                 ctypes.byref(state)))
        out.append(host.call("fmi2DoStep", c, fmi2Real(0.0), fmi2Real(1e-3), 1))
        host.dll.fmi2FreeInstance(c)
        return out

    def states():
        c = host.initialized()
        state, other = ctypes.c_void_p(), ctypes.c_void_p()
        size = ctypes.c_size_t()
        out = [host.call("fmi2GetFMUstate", c, ctypes.byref(state))]
        kept = state.value
        out.append(host.call("fmi2SerializedFMUstateSize", c, state, ctypes.byref(size)))
        buffer = (ctypes.c_char * (size.value + 100))()
        out.append(host.call("fmi2SerializeFMUstate", c, state, buffer, size.value + 100))
        out.append(host.call("fmi2FreeFMUstate", c, ctypes.byref(state)))
        other.value = kept  # the freed state, once more
        out += [host.call("fmi2FreeFMUstate", c, ctypes.byref(other)),
                host.call("fmi2SetFMUstate", c, other),
                host.call("fmi2SerializedFMUstateSize", c, other, ctypes.byref(size)),
                host.call("fmi2DoStep", c, fmi2Real(0.0), fmi2Real(1e-3), 1)]
        host.dll.fmi2FreeInstance(c)
        return out

    def instantiation():
        null_logger = fmi2CallbackFunctions()
        made = [host.instantiate(guid=b"{00000000-0000-0000-0000-000000000000}"),
                host.instantiate(guid=ctypes.c_char_p()),
                host.instantiate(kind=0),
                host.instantiate(uri=b""),
                host.instantiate(uri=ctypes.c_char_p()),
                host.instantiate(uri=b"file:///nonexistent/resources"),
                host.instantiate(callbacks=ctypes.byref(null_logger)),
                host.instantiate(callbacks=None),
                host.instantiate(name=ctypes.c_char_p())]
        # file:/... with every letter percent-encoded: a file URI all the same
        encoded = "".join(f"%{ord(ch):02X}" if ch.isalpha() else ch for ch in host.resources)
        made.append(host.instantiate(uri=f"file:{encoded}".encode()))
        out = [None if c is None else "instance" for c in made]
        for c in made:
            if c is not None:
                host.dll.fmi2FreeInstance(c)
        return out

    def freed():
        c = host.initialized()
        host.dll.fmi2FreeInstance(c)
        host.dll.fmi2FreeInstance(c)
        array, n = refs(real)
        return [host.call("fmi2GetReal", c, array, n, (fmi2Real * 1)()),
                host.call("fmi2DoStep", c, fmi2Real(0.0), fmi2Real(1e-3), 1),
                host.call("fmi2Terminate", c)]

    def sequence():
        c = host.instantiate()
        array, n = refs(real)
        value = (fmi2Real * 1)()
        out = [host.call("fmi2GetReal", c, array, n, value),
               host.call("fmi2ExitInitializationMode", c),
               host.call("fmi2EnterInitializationMode", c),  # before setupExperiment
               host.call("fmi2DoStep", c, fmi2Real(0.0), fmi2Real(1e-3), 1),
               host.call("fmi2Terminate", c),
               host.call("fmi2SetupExperiment", c, 0, 0.0, 0.0, 0, 0.0),
               host.call("fmi2EnterInitializationMode", c),
               host.call("fmi2SetupExperiment", c, 0, 0.0, 0.0, 0, 0.0),
               host.call("fmi2DoStep", c, fmi2Real(0.0), fmi2Real(1e-3), 1),
               host.call("fmi2ExitInitializationMode", c),
               host.call("fmi2ExitInitializationMode", c),
               host.call("fmi2SetupExperiment", c, 0, 0.0, 0.0, 0, 0.0),
               host.call("fmi2DoStep", c, fmi2Real(0.0), fmi2Real(1e-3), 1),
               host.call("fmi2DoStep", c, fmi2Real(0.0), fmi2Real(1e-3), 1),  # backwards
               host.call("fmi2DoStep", c, fmi2Real(math.nan), fmi2Real(1e-3), 1),
               host.call("fmi2DoStep", c, fmi2Real(0.5), fmi2Real(1e-3), 1),  # skips time
               host.call("fmi2DoStep", c, fmi2Real(1e-3), fmi2Real(1e-3), 1),
               host.call("fmi2Terminate", c),
               host.call("fmi2Terminate", c),
               host.call("fmi2DoStep", c, fmi2Real(2e-3), fmi2Real(1e-3), 1),
               host.call("fmi2GetReal", c, array, n, value)]
        host.dll.fmi2FreeInstance(c)
        return out

    return [("wraparound", wraparound), ("bad_state_bytes", bad_state_bytes),
            ("states", states), ("instantiation", instantiation), ("freed", freed),
            ("sequence", sequence)]


def main(path: str) -> None:
    host = Host(path)
    report = {}
    for name, case in cases(host):
        host.messages.clear()
        statuses = case()
        report[name] = {"statuses": statuses, "messages": host.messages[:]}
    print(json.dumps(report), flush=True)
    shutil.rmtree(host.unzip_dir, ignore_errors=True)


if __name__ == "__main__":
    main(sys.argv[1])
