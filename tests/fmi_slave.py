"""Open an FMU in fmpy with every log message captured (tests only)."""

import zipfile
from pathlib import Path

from fmpy import extract, fmi2, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

LABELS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]


class Slave:
    """An instantiated FMU: `vr[name]`, `set(**values)`, `get(*names)`, `messages`."""

    def __init__(self, path: Path, instance: str = "instance", unzip_dir: str | None = None):
        self.md = read_model_description(str(path))
        self.unzip_dir = unzip_dir or extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.messages: list[tuple[str, str]] = []

        def log(_env, _name, status, _category, message):
            self.messages.append((LABELS[status], message.decode("utf-8")))

        self._logger = fmi2CallbackLoggerTYPE(log)
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = self._logger
        callbacks.allocateMemory = fmi2.defaultCallbacks.allocateMemory
        callbacks.freeMemory = fmi2.defaultCallbacks.freeMemory
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=instance)
        self.fmu.instantiate(callbacks=callbacks, loggingOn=True)

    def start(self, **parameters) -> "Slave":
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(**parameters)
        self.fmu.exitInitializationMode()
        return self

    def set(self, **values) -> None:
        for name, value in values.items():
            if self.types[name] == "Integer":
                self.fmu.setInteger([self.vr[name]], [int(value)])
            else:
                self.fmu.setReal([self.vr[name]], [float(value)])

    def get(self, *names) -> list:
        out = []
        for name in names:
            if self.types[name] == "Integer":
                out += self.fmu.getInteger([self.vr[name]])
            else:
                out += self.fmu.getReal([self.vr[name]])
        return out

    def text(self) -> str:
        return "\n".join(message for _, message in self.messages)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def without_front(fmu: Path, target: Path) -> Path:
    """A copy of one of this project's FMUs as plain pythonfmu builds it: pythonfmu's library
    back in the place of the Linux front library (fmu_wrappers/fmi2_guard.c)."""
    with zipfile.ZipFile(fmu) as src:
        entries = {info.filename: src.read(info) for info in src.infolist()}
    identifier = read_model_description(str(fmu)).coSimulation.modelIdentifier
    binaries = "binaries/linux64"
    entries[f"{binaries}/{identifier}.so"] = entries.pop(f"{binaries}/{identifier}_pythonfmu.so")
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as dst:
        for name, data in entries.items():
            dst.writestr(name, data)
    return target
