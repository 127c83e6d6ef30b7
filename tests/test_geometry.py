import numpy as np

from fardp.geometry import absolute_pose, mat_to_quat, quat_to_mat, relative_action, rot6d_to_mat, mat_to_rot6d


def random_quat(rng, n):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q * np.sign(q[:, :1])


def test_quat_mat_round_trip():
    rng = np.random.default_rng(0)
    q = random_quat(rng, 50)
    np.testing.assert_allclose(mat_to_quat(quat_to_mat(q)), q, atol=1e-9)


def test_rot6d_round_trip():
    rng = np.random.default_rng(1)
    m = quat_to_mat(random_quat(rng, 20))
    np.testing.assert_allclose(rot6d_to_mat(mat_to_rot6d(m)), m, atol=1e-9)


def test_relative_absolute_inverse():
    rng = np.random.default_rng(2)
    ref = np.concatenate([rng.normal(size=3), random_quat(rng, 1)[0]])
    poses = np.concatenate([rng.normal(size=(10, 3)), random_quat(rng, 10)], axis=1)
    rel = relative_action(ref, poses)
    assert rel.shape == (10, 9)
    np.testing.assert_allclose(absolute_pose(ref, rel), poses, atol=1e-9)
    # the reference itself is the identity action
    ident = relative_action(ref, ref[None])[0]
    np.testing.assert_allclose(ident, [0, 0, 0, 1, 0, 0, 0, 1, 0], atol=1e-9)
