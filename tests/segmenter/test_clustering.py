"""Planted clusters are recovered; k = 1 is chosen where there is one; estimator conventions."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from sklearn.base import clone

from segmenter.baselines import (ElapsedTimePrior, GripperRule, LabelledGMM, SupervisedClassifier,
                                 TransitionStateClustering)
from segmenter.features import FeatureSet
from segmenter.gmm import MixtureScorer, select_and_fit
from segmenter.hierarchical import HierarchicalTSC


def planted(rng, n_per=60):
    """3 visual clusters; inside each, 2 kinematic sub-clusters with their own label (6 labels).
    Visual cluster c holds labels 2c and 2c + 1."""
    V, K, y = [], [], []
    for c in range(3):
        for s in range(2):
            V.append(rng.normal(0, 0.3, (n_per, 4)) + 8.0 * np.eye(4)[c])
            K.append(rng.normal(0, 0.3, (n_per, 3)) + (6.0 * s - 3.0) * np.eye(3)[c % 3])
            y.append(np.full(n_per, 2 * c + s))
    V, K, y = np.vstack(V), np.vstack(K), np.concatenate(y)
    n = len(y)
    fs = FeatureSet(V, K, np.zeros((n, 14)), np.arange(n) * 0.1, [n], ["planted"])
    return fs, y


def test_planted_hierarchy_is_recovered(rng):
    fs, y = planted(rng)
    model = HierarchicalTSC(visual_k_max=6, kinematic_k_max=4, random_state=0).fit(fs, y)
    assert model.visual_k_ == 3
    assert model.kinematic_k_ == [2, 2, 2]
    assert model.n_leaves_ == 6
    assert np.mean(model.predict(fs) == y) == 1.0
    leaves = model.predict_leaves(fs)
    assert len(np.unique(leaves)) == 6
    # each visual cluster's leaves name the two labels planted in it
    assert sorted(np.concatenate(model.leaf_labels_).tolist()) == [0, 1, 2, 3, 4, 5]
    fresh, y2 = planted(np.random.default_rng(1))
    assert np.mean(model.predict(fresh) == y2) > 0.99


def test_k1_is_chosen_for_one_gaussian(rng):
    X = rng.normal(size=(300, 3))
    for rule in ("bic", "silhouette_threshold"):
        scorer, sel = select_and_fit(X, 1, 6, k1_rule=rule, k1_silhouette_threshold=0.5)
        assert sel.k == 1, (rule, sel)
        assert "k = 1" in sel.reason
    X2 = np.vstack([X, X + 20])
    _, sel = select_and_fit(X2, 1, 6)
    assert sel.k == 2 and sel.silhouettes[2] == max(sel.silhouettes.values())


def test_k_is_capped_by_frames_and_range(rng):
    X = rng.normal(size=(25, 2))
    _, sel = select_and_fit(X, 1, 10, min_cluster_frames=10)
    assert max(sel.silhouettes) <= 2


def test_empty_components_are_pruned(rng):
    from sklearn.mixture import GaussianMixture

    X = rng.normal(size=(200, 2))
    gmm = GaussianMixture(3, random_state=0).fit(X)
    full = MixtureScorer(gmm)
    pruned = MixtureScorer(gmm, keep=np.array([0, 2]))
    assert pruned.n_components == 2
    assert np.allclose(np.exp(pruned.log_weights).sum(), 1.0)
    # the scorer reproduces sklearn's predict exactly
    assert np.array_equal(full.predict(X), gmm.predict(X))
    assert set(np.unique(pruned.predict(X))) <= {0, 1}


@pytest.mark.parametrize("ct", ["full", "diag", "tied", "spherical"])
def test_scorer_matches_sklearn(rng, ct):
    from sklearn.mixture import GaussianMixture

    X = np.vstack([rng.normal(size=(100, 3)), rng.normal(size=(100, 3)) + 4])
    gmm = GaussianMixture(3, covariance_type=ct, random_state=0).fit(X)
    assert np.allclose(MixtureScorer(gmm).log_prob(X), gmm._estimate_weighted_log_prob(X))


ESTIMATORS = [HierarchicalTSC(visual_k_max=5), LabelledGMM(features="kinematic", k_max=5),
              TransitionStateClustering(n_regimes=4), ElapsedTimePrior(bin_s=0.5),
              GripperRule(), SupervisedClassifier(C=0.5)]


@pytest.mark.parametrize("est", ESTIMATORS, ids=lambda e: type(e).__name__)
def test_clone_and_get_params(est, rng):
    params = est.get_params()
    c = clone(est)
    assert c is not est and c.get_params() == params
    c.set_params(**params)
    fs, y = planted(rng, n_per=30)
    fs.kinematic_raw[:, 13] = np.where(y % 2, 0.05, 0.6)  # a grip signal for the rule
    fitted = c.fit(fs, y)
    assert fitted is c
    assert any(k.endswith("_") and not k.startswith("_") for k in vars(c))
    pred = c.predict(fs)
    assert pred.shape == y.shape
    assert not any(k.endswith("_") for k in vars(clone(c)))  # clone drops fitted state


def test_feature_level_estimators_from_segmenter_also_clone(config):
    from segmenter.features import FeaturePipeline, VisualFeatureExtractor
    from segmenter.model import Segmenter

    for est in (Segmenter(config), FeaturePipeline(config.visual, config.autoencoder),
                VisualFeatureExtractor(config.visual, config.autoencoder, random_state=3)):
        c = clone(est)
        assert c.get_params().keys() == est.get_params().keys()


def test_a_node_with_one_frame_gets_one_gaussian():
    scorer, sel = select_and_fit(np.ones((1, 3)), 1, 4)
    assert sel.k == 1 and "only 1 frame" in sel.reason
    assert scorer.predict(np.zeros((2, 3))).tolist() == [0, 0]


def coarse_and_fine(rng, n_per=80):
    """4 labels in 2 far-apart visual groups (labels 0, 1 near -20; 2, 3 near +20), each label a
    tight blob 3 apart from its neighbour: silhouette prefers k = 2; kinematics are pure noise."""
    centres = [-21.5, -18.5, 18.5, 21.5]
    V = np.vstack([rng.normal(c, 0.5, (n_per, 2)) for c in centres])
    y = np.repeat(np.arange(4), n_per)
    K = rng.normal(size=(len(y), 3))
    n = len(y)
    return FeatureSet(V, K, np.zeros((n, 14)), np.arange(n) * 0.1, [n], ["coarse"]), y


def test_a_k_that_cannot_name_every_segment_is_passed_over(rng):
    """The silhouette's coarse peak (k = 2 for 4 segments) is kept only when the naming rule is
    off; with it, the next k by silhouette that names all 4 segments is kept, and says why."""
    fs, y = coarse_and_fine(rng)
    _, plain = select_and_fit(fs.visual, 2, 6)
    assert plain.k == 2 and max(plain.silhouettes, key=plain.silhouettes.get) == 2

    off = LabelledGMM(features="visual", k_max=6, name_every_segment=False,
                      random_state=0).fit(fs, y)
    on = LabelledGMM(features="visual", k_max=6, random_state=0).fit(fs, y)
    assert off.k_ == 2 and len(set(off.labels_)) == 2
    assert on.k_ >= 4 and set(on.labels_) == {0, 1, 2, 3}
    assert on.selection_.named[2] == 2 and on.selection_.named[on.k_] == 4
    assert "k = 2 names 2 of 4 segments" in on.selection_.reason
    assert np.mean(on.predict(fs) == y) > 0.95 > 0.6 > np.mean(off.predict(fs) == y)

    h_off = HierarchicalTSC(visual_k_max=6, name_every_segment=False, random_state=0).fit(fs, y)
    h_on = HierarchicalTSC(visual_k_max=6, random_state=0).fit(fs, y)
    assert h_off.visual_k_ == 2 and len(set(np.concatenate(h_off.leaf_labels_))) < 4
    assert h_on.visual_k_ >= 4
    assert set(np.concatenate(h_on.leaf_labels_).tolist()) == {0, 1, 2, 3}
    assert np.mean(h_on.predict(fs) == y) > 0.95


def test_a_kinematic_level_must_name_the_segments_its_visual_cluster_holds(rng):
    """One visual cluster holding 4 segments that only kinematics tell apart, coarsely (k = 2)
    and finely: the sub-level keeps the silhouette's k = 2 with the rule off, and with it a k
    that names all 4. Kinematics with no structure (the test above: pure noise under each
    visual cluster) are never split to name leaves by noise; the k = 1 decision stands."""
    coarse, y = coarse_and_fine(rng)
    fs = replace(coarse, visual=rng.normal(size=(len(y), 2)), kinematic=coarse.visual)
    kw = dict(visual_k_max=1, kinematic_k_max=6, random_state=0)
    off = HierarchicalTSC(name_every_segment=False, **kw).fit(fs, y)
    on = HierarchicalTSC(**kw).fit(fs, y)
    assert off.visual_k_ == on.visual_k_ == 1
    assert off.kinematic_k_ == [2] and len(set(off.leaf_labels_[0].tolist())) == 2
    sub = on.selection_["kinematic"][0]
    assert on.kinematic_k_[0] >= 4 and set(on.leaf_labels_[0].tolist()) == {0, 1, 2, 3}
    assert sub.named[2] == 2 and "k = 2 names 2 of 4 segments" in sub.reason
    assert np.mean(on.predict(fs) == y) > 0.95 > 0.6 > np.mean(off.predict(fs) == y)

    noise = replace(coarse, kinematic=rng.normal(size=(len(y), 3)))
    flat_noise = HierarchicalTSC(visual_k_max=6, random_state=0).fit(noise, y)
    assert all(k == 1 for k in flat_noise.kinematic_k_)
    assert all(not s.named for s in flat_noise.selection_["kinematic"])


def test_where_no_k_names_every_segment_the_one_naming_most_is_kept(rng):
    """Two labels drawn from the same blob can never both be named: the rule keeps the
    silhouette's choice among the k that name the most, and says so."""
    fs, y = coarse_and_fine(rng)
    y = np.where(y == 3, rng.choice([3, 4], size=len(y)), y)  # 3 and 4 share one blob
    model = LabelledGMM(features="visual", k_max=4, random_state=0).fit(fs, y)
    assert set(model.labels_) <= {0, 1, 2, 3, 4} and len(set(model.labels_)) == 4
    assert max(model.selection_.named.values()) == 4
    assert "the most (4)" in model.selection_.reason


def test_the_kinematic_level_can_use_full_covariances_where_the_visual_level_uses_diagonal(rng):
    """Two kinematic sub-clusters per visual cluster, parallel correlated streaks (velocity
    along position, say): the option gives the kinematic level full covariances, the visual
    level keeps diagonal ones, and the sub-clusters are recovered. (At this separation the
    diagonal default recovers them too; the test is of the option's wiring, not of full
    covariances being needed.)"""
    V, K, y = [], [], []
    for c in range(2):
        for s in range(2):
            u = rng.uniform(-1.5, 1.5, 150)
            offset = (1.5 if s else -1.5) * np.array([1.0, -1.0]) / np.sqrt(2)
            streak = np.c_[u, u] + offset + rng.normal(0, 0.15, (150, 2))
            V.append(rng.normal(0, 0.3, (150, 4)) + 8.0 * np.eye(4)[c])
            K.append(streak)
            y.append(np.full(150, 2 * c + s))
    V, K, y = np.vstack(V), np.vstack(K), np.concatenate(y)
    n = len(y)
    fs = FeatureSet(V, K, np.zeros((n, 14)), np.arange(n) * 0.1, [n], ["streaks"])
    full = HierarchicalTSC(visual_k_max=4, kinematic_k_max=2, random_state=0,
                           kinematic_covariance_type="full").fit(fs, y)
    assert full.visual_.covariance_type == "diag"
    assert all(s.covariance_type == "full" for s in full.kinematic_)
    assert np.mean(full.predict(fs) == y) > 0.97
    assert clone(full).get_params()["kinematic_covariance_type"] == "full"
    # the default: both levels diagonal
    diag = HierarchicalTSC(visual_k_max=4, kinematic_k_max=2, random_state=0).fit(fs, y)
    assert all(s.covariance_type == "diag" for s in diag.kinematic_)
