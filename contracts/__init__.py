"""The contracts that ``study``, ``segmenter`` and ``analysis`` share, with no dependency on any of
them: the task's label vocabulary (:mod:`contracts.labels`), trial outcomes
(:mod:`contracts.outcomes`), conditions and phases (:mod:`contracts.conditions`), the per-trial
metrics (:mod:`contracts.metrics`), the NASA-TLX
field names (:mod:`contracts.tlx`) and forms (:mod:`contracts.tlx_form`), the operator and
online-segmenter interfaces with the timings
record (:mod:`contracts.interfaces`), the file names inside a study folder
(:mod:`contracts.files`), the configuration error with its one-line checks
(:mod:`contracts.errors`), and free text's limits and safe display (:mod:`contracts.text`).

See ``docs/design.md`` ("Contracts").
"""
