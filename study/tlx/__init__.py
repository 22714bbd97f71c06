"""NASA-TLX: subscales and scoring (:mod:`.scales`), the command-line form (:mod:`.form`), paper
forms with double data entry (:mod:`.paper`) and the synthetic response model (:mod:`.model`;
:func:`study.session.model_forms.model_form` takes its form for a block into the study)."""
from study.tlx.form import run_form
from study.tlx.model import (BlockObservations, ParticipantTraits, TlxModelConfig,
                             TlxResponseModel, block_rng, participant_rng)
from study.tlx.paper import paper_form_yaml, read_paper_form
from study.tlx.scales import (KEYS, PAIRS, SUBSCALES, Pick, TlxError, TlxForm, compare_forms,
                              presentation, presentation_rng, raw_tlx, weighted_workload,
                              weights_from_picks)

__all__ = [
    "KEYS", "PAIRS", "SUBSCALES", "Pick", "TlxError", "TlxForm", "compare_forms", "presentation",
    "presentation_rng",
    "raw_tlx", "weighted_workload", "weights_from_picks", "run_form", "read_paper_form",
    "paper_form_yaml", "BlockObservations", "ParticipantTraits", "TlxModelConfig",
    "TlxResponseModel", "block_rng", "participant_rng",
]
