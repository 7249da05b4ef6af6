"""Registers the sim-user input: the practised person, or with ``preset: oracle`` the labelled ceiling."""
import lila_core

from .config import SimUserConfig


def sim_user(config: SimUserConfig):  # type: ignore[no-untyped-def]
    if config.preset == "oracle":
        from .oracle import OracleUser

        return OracleUser(config)
    from .person import SimPerson

    return SimPerson(config)


@lila_core.hookimpl
def register_inputs(register):
    register("sim-user", sim_user, config=SimUserConfig, plays_person=True)
