"""A standard-library-only FMI 2.0 co-simulation host, run by a bare interpreter in the tests.

usage: python bare_host.py JOB.json   (prints JSON: the output rows, the FMU's modules, this
interpreter's prefix and which of the project's dependencies it could import)
JOB: {"fmu": path, "parameters": {name: value}, "inputs": {name: value}, "steps": n,
      "step": h, "outputs": [names]}
It proves an FMU runs with nothing installed: no fmpy, no pythonfmu, no numpy, no project code.
"""

import ctypes
import importlib.util
import json
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_char_p)
ALLOC = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t)
FREE = ctypes.CFUNCTYPE(None, ctypes.c_void_p)
STEP_FINISHED = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int)


class Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOGGER), ("allocateMemory", ALLOC), ("freeMemory", FREE),
                ("stepFinished", STEP_FINISHED), ("componentEnvironment", ctypes.c_void_p)]


def main(job_path: str) -> None:
    job = json.loads(Path(job_path).read_text())
    # What this interpreter could import before the FMU puts its resources on sys.path.
    installed = [m for m in ("numpy", "fmpy", "pythonfmu", "plant", "fmu_wrappers")
                 if importlib.util.find_spec(m) is not None]
    folder = Path(tempfile.mkdtemp(prefix="bare_host_"))
    zipfile.ZipFile(job["fmu"]).extractall(folder)
    root = ET.parse(folder / "modelDescription.xml").getroot()
    ident = root.find("CoSimulation").get("modelIdentifier")
    variables = {v.get("name"): (int(v.get("valueReference")), v[0].tag)
                 for v in root.find("ModelVariables")}
    lib = ctypes.CDLL(str(folder / "binaries" / "linux64" / f"{ident}.so"))
    libc = ctypes.CDLL(None)
    libc.calloc.restype = ctypes.c_void_p
    libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    messages = []
    callbacks = Callbacks(
        LOGGER(lambda env, name, status, cat, msg: messages.append(msg.decode())),
        ALLOC(lambda n, size: libc.calloc(n, size)), FREE(lambda p: libc.free(p)),
        STEP_FINISHED(0), None)
    lib.fmi2Instantiate.restype = ctypes.c_void_p
    lib.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                                    ctypes.c_char_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_int]
    c = lib.fmi2Instantiate(b"bare", 1, root.get("guid").encode(),
                            (folder / "resources").as_uri().encode(), ctypes.byref(callbacks),
                            0, 1)
    assert c, messages
    c = ctypes.c_void_p(c)

    def set_value(name, value):
        vr, kind = variables[name]
        ref = (ctypes.c_uint * 1)(vr)
        if kind == "Integer":
            check(lib.fmi2SetInteger(c, ref, 1, (ctypes.c_int * 1)(int(value))))
        else:
            check(lib.fmi2SetReal(c, ref, 1, (ctypes.c_double * 1)(value)))

    def check(status):
        if status != 0:
            raise SystemExit(f"FMI status {status}: {messages}")

    lib.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    check(lib.fmi2SetupExperiment(c, 0, ctypes.c_double(0.0), ctypes.c_double(0.0), 0,
                                  ctypes.c_double(0.0)))
    check(lib.fmi2EnterInitializationMode(c))
    for name, value in job["parameters"].items():
        set_value(name, value)
    check(lib.fmi2ExitInitializationMode(c))
    out_refs = (ctypes.c_uint * len(job["outputs"]))(*(variables[n][0] for n in job["outputs"]))
    out = (ctypes.c_double * len(job["outputs"]))()
    rows, t = [], 0.0
    for _ in range(job["steps"]):
        for name, value in job["inputs"].items():
            set_value(name, value)
        check(lib.fmi2DoStep(c, t, job["step"], 1))
        t += job["step"]
        check(lib.fmi2GetReal(c, out_refs, len(job["outputs"]), out))
        rows.append(list(out))
    check(lib.fmi2Terminate(c))
    lib.fmi2FreeInstance(c)
    print(json.dumps({"rows": rows, "modules": sorted(m for m in sys.modules if "qcs_" in m),
                      "prefix": sys.prefix, "installed": installed}))


if __name__ == "__main__":
    main(sys.argv[1])
