"""The synthetic participant's NASA-TLX forms taken into the study: the response model
(:mod:`study.tlx.model`) answers from a block's observed trials, and the form is stored as model
output."""
from __future__ import annotations

from typing import Optional

from study.storage import StudyStore, TlxResult
from study.tlx.model import TlxResponseModel, block_rng, participant_rng


def model_form(store: StudyStore, session_id: int, block: int,
               model: Optional[TlxResponseModel] = None, *, actor: str = "harness"
               ) -> TlxResult:
    """Take the response model's form for a synthetic participant's block and store it.

    The observations come from the block's trials (``store.block_observations``), the traits
    from (study seed, participant index), the form from (study seed, participant index, block);
    it is stored with ``store.add_tlx`` as model output (``source='model'``), with its
    provenance, in the form the session's protocol declares.

    Parameters
    ----------
    store : StudyStore
        The study.
    session_id : int
        The session (of a synthetic participant: the store refuses a person's).
    block : int
        The block just finished, one that takes a NASA-TLX form.
    model : TlxResponseModel, optional
        The model (default: :class:`TlxResponseModel` with its documented configuration and the
        session's NASA-TLX form; a model of another form is refused by the store).
    actor : str
        Who stores the form, for the audit log.

    Returns
    -------
    TlxResult
        What ``store.add_tlx`` returned (a model form is ``confirmed`` at once).
    """
    s = store.session(session_id)
    model = model or TlxResponseModel(form=store.tlx_form_spec(session_id))
    seed = s.study_seed or 0
    obs = store.block_observations(session_id, block)
    traits = model.traits(participant_rng(seed, s.participant_index))
    form, provenance = model.respond(obs, traits, block_rng(seed, s.participant_index, block))
    return store.add_tlx(session_id, block, form, source="model", model_info=provenance,
                         entered_by="model", actor=actor)
