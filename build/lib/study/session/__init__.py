"""Participant sessions: the protocol engine that runs a participant's planned trials on the
apparatus, commits each trial the moment it ends and takes the NASA-TLX forms."""
from study.session.runner import RunConfig, run_participant

__all__ = ["RunConfig", "run_participant"]
