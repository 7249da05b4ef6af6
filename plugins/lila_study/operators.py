"""The input a study builds its operators from, found by the role it declares (``InputDevice.plays_person``), as a
third party's would be, never by name."""
from __future__ import annotations

from lila_core import ConfigError, InputDevice
from lila_core.plugins import Registry


def simulated_person(registry: Registry, name: str | None = None) -> str:
    """The input a study builds its operators from: ``name`` when given, else the one installed input that
    declares ``plays_person`` (found as a third party's would be); a ConfigError says which to choose."""
    persons = [n for n in registry.names("inputs")
               if registry.get("inputs", n).declared(InputDevice, "plays_person")]
    if name is not None:
        if name not in persons:
            raise ConfigError(f"--user type={name}: not a simulated person; installed: {', '.join(persons) or 'none'}")
        return name
    if len(persons) != 1:
        raise ConfigError("no simulated person is installed (an input that declares plays_person)" if not persons
                          else f"several simulated persons are installed ({', '.join(persons)}): choose one with "
                               "--user type=NAME")
    return persons[0]
