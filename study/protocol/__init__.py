"""Protocols: the schema (:mod:`.schema`), session plans (:mod:`.plan`) and participant IDs and
metadata (:mod:`.participants`)."""
from study.protocol.participants import (ask_consent, ask_metadata, check_metadata,
                                         check_participant_id)
from study.protocol.plan import (condition_order, make_plan, plan_lines, plan_rng, validate_plan,
                                 williams_rows)
from study.protocol.schema import (CONDITIONS, PHASES, BlockConfig, ParticipantField,
                                   ProtocolConfig)

__all__ = ["ask_consent", "ask_metadata", "CONDITIONS", "PHASES", "BlockConfig",
           "ParticipantField", "ProtocolConfig",
           "check_metadata", "check_participant_id", "condition_order", "make_plan",
           "plan_lines", "plan_rng", "validate_plan", "williams_rows"]
