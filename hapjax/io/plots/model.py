"""Model figures: the inhibition profile I(d) and the three Beta likelihoods (paper Fig. 8)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_model(params, path, shape=(30, 60, 1)):
    """Fig. 8 analogue: a) I(d) over d ∈ [0, 1] (and in cm on the default grid); b) the Beta
    densities P(I|O), P(U|O), P(S|O,T)."""
    import jax.numpy as jnp

    from hapjax.model import target as tar

    d = np.linspace(0, 1, 2001)
    I = np.asarray(tar.inhibition(jnp.asarray(d, jnp.float32), params.alpha, params.beta))
    x = np.linspace(1e-3, 1 - 1e-3, 999)
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.4))
    ax[0].plot(d, I, c="k")
    ax[0].set_xlabel("d = ‖v − ô‖ / d_max")
    ax[0].set_ylabel("I(d)")
    ax[0].set_title(f"a) inhibition of return (α={float(params.alpha):g}, β={float(params.beta):g})")
    dm = tar.d_max(shape)
    sec = ax[0].secondary_xaxis("top", functions=(lambda q: q * dm, lambda q: q / dm))
    sec.set_xlabel("distance (cm, default grid)")
    ins = ax[0].inset_axes([0.45, 0.15, 0.5, 0.45])
    dd = np.linspace(0, 0.1, 500)
    ins.plot(dd * dm, np.asarray(tar.inhibition(jnp.asarray(dd, jnp.float32), params.alpha, params.beta)), c="k")
    ins.set_xlabel("cm", fontsize=7)
    ins.tick_params(labelsize=7)
    for name, a, b, c in (("P(I|O)", params.beta_I_a, params.beta_I_b, "tab:blue"),
                          ("P(U|O)", params.beta_U_a, params.beta_U_b, "tab:orange"),
                          ("P(S|O,T)", params.beta_S_a, params.beta_S_b, "tab:green")):
        y = np.exp(np.asarray(tar.log_beta(jnp.asarray(x, jnp.float32), a, b)))
        ax[1].plot(x, y, c=c, label=f"{name} = Beta({float(a):g}, {float(b):g})")
    ax[1].set_xlabel("I, U or S")
    ax[1].set_ylabel("density")
    ax[1].set_title("b) likelihoods of π_tar")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)
