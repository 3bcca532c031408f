"""Typed config of ``nlos-train`` / ``nlos-eval`` (Hydra structured configs) and its checks.

Groups in ``conf/``: ``model`` (the UNet's shape), ``loss``, ``optim``, ``data`` and ``experiment``
(presets in Hydra's experiment style, ``# @package _global_``). Value errors raise
:class:`nlos_render.config.ConfigError`, one line naming key and value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf, open_dict

from nlos_learn.models.front import FRONTS
from nlos_learn.models.unet import HEADS, N_SCALES, NLOS_OT, SUBSPACE
from nlos_render.config import ConfigError, plain
from nlos_render.corpus.config import GenerateConfig, register_generate_configs

CONF_DIR = str(Path(__file__).resolve().parents[1] / "conf")

# Keys that say how a run executes, not what it computes: left out of the run directory name,
# so `train.epochs=20` on the same command line continues the same run.
EXECUTION_KEYS = (
    "experiment",
    "train.epochs",
    "train.resume",
    "train.threads",
    "train.tensorboard",
    "data.workers",
    "data.basis_cache",
)


@dataclass
class ModelConfig:
    """The UNet (nlos_learn/models/unet.py), or NLOS-OT (nlos_learn/models/nlos_ot.py) when
    ``name`` is ``nlos_ot``. ``resolution`` / ``spots``: what the model is built for; None takes
    the data's, a value that differs from the data's is an error."""

    name: str = "unet"  # nlos_ot: NLOS-OT; any other name: the UNet
    depth: int = 8  # encoder (and decoder) layers; H, W must be multiples of 2^depth
    base: int = 64  # channels of the first encoder layer, doubling per layer ...
    cap: int = 512  # ... up to this
    head: str = "sigmoid"  # sigmoid (paper), tanh (Chen et al. 2019), identity
    dropout: float = 0.0  # on the innermost decoder layers (Chen et al. 2019 / pix2pix: 0.5)
    dropout_layers: int = 3
    resolution: list[int] | None = None  # noqa: UP007  (H, W) px of the stacks
    spots: int | None = None  # noqa: UP007  number of laser spots in the input
    # UNet and NLOS-OT: none (the paper's input); standardize: the stack standardised per
    # pixel; lmmse: that plus the linear-MMSE estimate of f as one more channel
    # (nlos_learn/models/front.py)
    front: str = "none"
    front_fit: int = 2048  # training items whose statistics the lmmse front uses
    # NLOS-OT only (the UNet ignores them):
    latent: int = 256  # channels of the latent map (a vector at H = W = 2^depth)
    ae_epochs: int = 0  # epochs of stage 1 (the target autoencoder); >= 1 for nlos_ot
    latent_weight: float = 1.0  # stage 2 loss: latent_weight MSE(z_stack, z_target) + loss
    # SubspaceMLP only (name: subspace_mlp; depth/base/cap/dropout unused):
    hidden: int = 512  # MLP width
    layers: int = 3  # hidden layers
    prior_var: float = 0.2  # Wiener prior variance per singular component, f units^2


@dataclass
class LossConfig:
    """sum_k gamma_k MSE_k + alpha sum_k beta_k (1 - SSIM_k), k = 3 scales, coarse to fine."""

    gamma: list[float] = field(default_factory=lambda: [0.6, 0.8, 1.0])
    beta: list[float] = field(default_factory=lambda: [0.6, 0.8, 1.0])
    alpha: float = 0.05
    data_range: float = 1.0  # of f (cell values in [0, 1])
    sigma: float = 1.5  # SSIM Gaussian window (11 px)


@dataclass
class OptimConfig:
    """Adam with lr(epoch) = lr / (1 + decay epoch), epoch from 0 (paper: 5e-5, 1/3)."""

    lr: float = 5.0e-5
    decay: float = 0.3333333333333333
    betas: list[float] = field(default_factory=lambda: [0.9, 0.999])
    weight_decay: float = 0.0


@dataclass
class DataConfig:
    """``source=corpus``: a materialised corpus (``<run dir>/corpus`` of nlos-generate) and its
    split; ``source=stream``: samples composed on the fly (BasisStream) from the corpus config
    that ``nlos-generate <generate>`` would write, with the split that corpus would have."""

    source: str = "stream"
    corpus_dir: str = ""
    generate: list[str] = field(default_factory=lambda: ["corpus=units_small"])
    spots: str = "all"  # "all", "1" (centre), "3x3" (the paper's ablation)
    clean: bool = False  # train on y_clean (noise-free) instead of y
    physics: bool = False  # add A^T y / diag(A^T A) (analytic basis) as one more input channel
    limit_train: int = 0  # use only the first n training samples (0: all)
    limit_val: int = 0
    workers: int = 0  # DataLoader workers (the data are the same for any number)
    basis_cache: str = "~/.cache/nlos/basis"


@dataclass
class TrainLoopConfig:
    epochs: int = 10
    batch_size: int = 4  # paper
    patience: int = 0  # early stopping: epochs without a better val SSIM; 0 disables
    min_delta: float = 0.0  # "better" = above the best so far by more than this
    threads: int = 0  # torch intra-op threads; 0 keeps torch's default
    device: str = "cpu"
    resume: bool = True  # continue from <run dir>/checkpoints/last.pt when it exists
    tensorboard: bool = True  # <run dir>/tb (when tensorboard is installed)


@dataclass
class TrainConfig:
    """Top-level config of ``nlos-train``."""

    name: str = "default"  # run directory: outputs/train/<name>/<overrides>
    model: ModelConfig = MISSING
    loss: LossConfig = MISSING
    optim: OptimConfig = MISSING
    data: DataConfig = MISSING
    train: TrainLoopConfig = field(default_factory=TrainLoopConfig)
    seed: int = 0
    progress: bool = True  # a bar per epoch on a terminal, a line per 10% otherwise


@dataclass
class GeometryConfig:
    """method=lattice: candidate values of one scene key; per stack the decoder takes the value
    whose least-squares residual is smallest (nlos_learn/decoders/refine.py, GeometrySearch)."""

    key: str = "scene.target.distance"  # a numeric key of the run's corpus config
    candidates: list[float] = field(default_factory=list)  # []: the run's own value only


@dataclass
class CalibrateConfig:
    """method=lattice: self-calibration of the assumed scene from the stacks
    (nlos_learn/decoders/calibrate.py). ``fit``: the scene keys fitted ([]: the gain alone),
    each with the 1-sigma ``spread`` a user's calibration leaves (m, deg; "a.0": element 0 of
    the list a); the stack's gain is integrated out with relative spread ``gain_sigma``.
    ``joint``: first fit the keys jointly over the evaluated stacks (one setup);
    ``per_stack``: then refit each stack's own geometry too (or only, without ``joint``).
    ``known``: the split's first ``known`` samples are captures of known targets (a
    calibration capture: their truths are given to the fit, they are not scored); the fit
    then includes the lateral offset ``scene.target.center`` (only known targets pin it: the
    stacks of unknown ones leave it free; docs/reconstruction.md).
    Assuming ``transport.orders=-1``, the fit to unknown stacks starts with a coarse search
    of the scene that decodes ``profile`` of them (0: none; decoders/calibrate_pairs.py)."""

    enabled: bool = True
    fit: list[str] = field(
        default_factory=lambda: ["scene.target.distance", "scene.target.yaw", "scene.target.pitch"]
    )
    spread: dict[str, float] = field(
        default_factory=lambda: {
            "scene.target.distance": 0.01,
            "scene.target.center.0": 0.01,
            "scene.target.center.1": 0.01,
            "scene.target.yaw": 1.0,
            "scene.target.pitch": 1.0,
        }
    )
    gain_sigma: float = 0.05
    joint: bool = True
    per_stack: bool = False
    rounds: int = 3  # per_stack: decode / refit rounds at most
    known: int = 0  # the split's first samples taken as known calibration targets
    profile: int = 4  # orders=-1, no known targets: stacks the coarse scene search decodes


@dataclass
class SolverConfig:
    """Parameters of the numerical baselines (nlos_learn/decoders/solvers.py)."""

    rel_lambda: float = 1.0e-6  # tikhonov: lambda / s_max^2
    rtol: float = 1.0e-6  # tsvd: keep s_i > rtol s_max
    rel_mu: float = 1.0e-4  # fista, fista_tv: mu / |A^T y|_inf
    iterations: int = 2000  # fista, fista_tv, jvc
    tv_iterations: int = 50  # fista_tv: FGP iterations per TV prox
    relaxation: float = 1.0  # jvc: r0 s_max^2, in (0, 2]


@dataclass
class SamplerConfig:
    """The Bayes reference's engine: ``lattice`` (exact MAP and the states within ``spread``
    nats of it by lattice decoding, :class:`nlos_learn.decoders.lattice.LatticeSearch`) or
    ``tempering`` (the parallel-tempering sampler,
    :class:`nlos_learn.bayes.tempering.ParallelTempering`, with the keys after ``max_states``)."""

    engine: str = "lattice"
    lam: float = 15.0  # nats per off-binary entry (exact for any > 0; 6-30 search fastest)
    spread: float = 12.0  # nats: the posterior mean sums the states this close to the MAP
    max_nodes: int = 20_000_000  # per target and phase (~0.5 s); beyond: not certified
    max_states: int = 4096
    # nlos-eval method=lattice: the count range of its prior, "prior" (the corpus's) or
    # "any" (0..J lit cells, uniform: hand-made targets beyond the training prior)
    counts: str = "prior"
    sweeps: int = 1200
    burn: int = 400  # sweeps discarded (the ladder adapts during them)
    # 32 from 1e-6: swap acceptance 0.3-0.45 at every rung after adaptation; 16 from 1e-3 left
    # the hottest chain frozen (0.3% of moves accepted) on the board 0.1 m from the wall
    temperatures: int = 32
    beta_min: float = 1.0e-6  # hottest inverse temperature (beta = 1: the posterior)
    groups: int = 4  # independent ladders started apart (R-hat over them)
    block: int = 3  # heat-bath block side (2^(block^2) configurations); 0: none
    block_every: int = 2
    seed: int = 0


@dataclass
class EvalConfig:
    """Top-level config of ``nlos-eval``: a trained run (or a solver) on a split of the run's
    data (its provenance.json)."""

    run_dir: str = MISSING  # an nlos-train run directory
    checkpoint: str = "best"  # best or last (method=model)
    method: str = "model"  # model, tikhonov, tsvd, fista, fista_tv, jvc
    split: str = "test"
    corpus_dir: str = ""  # another materialised corpus to evaluate on ("": the run's data)
    # a JSON object {name: rows x cols array of 0/1, row 0 = top}: those targets rendered
    # under the run's protocol, noise included (each its own draw), instead of the split
    targets: str = ""
    # a fresh test set: the run's corpus config with this seed (targets and noise unseen in
    # training); None: the run's own split
    seed: int | None = None
    limit: int = 0  # first n samples of the split (0: all)
    figure: int = 6  # samples shown in figure.png (0: no figure)
    warmup: int = 5  # FPS: untimed forwards (batch 1) before the timed ones
    fps_iters: int = 20
    threads: int = 0  # torch intra-op threads; 0 keeps torch's default
    device: str = "cpu"
    out_dir: str = ""  # default: <run_dir>/eval/<split>-<method>
    # (H, W) px at which SSIM and PSNR are computed; []: the image grid. [256, 256] scores a
    # 32 px reconstruction at the paper's image size (both nearest-upsampled: the same PSNR,
    # an SSIM comparable with the paper's Table 1).
    metric_size: list[int] = field(default_factory=list)
    # "search": refine the method's output by local search on its stack's posterior
    # (nlos_learn/decoders/refine.py; unit targets of a basis-composed corpus)
    refine: str = "none"
    solver: SolverConfig = field(default_factory=SolverConfig)
    # method=posterior: the Bayes reference on the run's own prior and protocol; its image is
    # the posterior mean ("mean") or the most probable state found ("map"); under the assumed
    # transport.orders=-1 nlos-bound's search on the exact energy (not certified). method=lattice:
    # the decoder's MAP ("map"), or the weighted mean of its states within posterior.spread
    # nats ("mean"). "sharp" (either): that mean with the cells lit with posterior
    # probability below sharp_threshold set dark. "auto": the posterior's mean, the
    # decoder's MAP
    posterior: SamplerConfig = field(default_factory=SamplerConfig)
    estimate: str = "auto"
    sharp_threshold: float = 0.5  # estimate=sharp, in (0, 1): 0.5 keeps the marginal MAP's cells
    geometry: GeometryConfig = field(default_factory=GeometryConfig)
    calibrate: CalibrateConfig = field(default_factory=CalibrateConfig)
    # the scene every physics-based method assumes: the run's own corpus config changed by
    # these keys only, e.g. assume.scene.target.distance=0.102 (nlos_learn/assumption.py);
    # a corpus_dir= corpus supplies stacks and truths, and summary.json's "mismatch" lists
    # every scene/target/noise/transport key where it differs from the assumption
    assume: dict[str, Any] = field(default_factory=dict)
    progress: bool = True  # a bar on a terminal, a line per 10% otherwise


ESTIMATES = ("auto", "mean", "map", "sharp")
METHODS = ("model", "tikhonov", "tsvd", "fista", "fista_tv", "jvc", "posterior", "lattice")


def validate_eval(cfg: DictConfig) -> None:
    """Check an eval config; raise :class:`ConfigError` on the first bad value."""
    if OmegaConf.is_missing(cfg, "run_dir"):
        raise ConfigError("run_dir", None, "is required: an nlos-train run directory")
    if not (Path(cfg.run_dir) / "provenance.json").is_file():
        raise ConfigError(
            "run_dir", cfg.run_dir, "holds no provenance.json (not an nlos-train run)"
        )
    if cfg.method not in METHODS:
        raise ConfigError("method", cfg.method, f"choose one of {list(METHODS)}")
    if cfg.checkpoint not in ("best", "last"):
        raise ConfigError("checkpoint", cfg.checkpoint, "choose one of ['best', 'last']")
    if cfg.refine not in ("none", "search"):
        raise ConfigError("refine", cfg.refine, "choose one of ['none', 'search']")
    if cfg.estimate not in ESTIMATES:
        raise ConfigError("estimate", cfg.estimate, f"choose one of {list(ESTIMATES)}")
    if not 0.0 < cfg.sharp_threshold < 1.0:
        raise ConfigError("sharp_threshold", cfg.sharp_threshold, "must lie in (0, 1)")
    validate_sampler(cfg, "posterior")
    cal = cfg.calibrate
    if not (cal.gain_sigma > 0 and math.isfinite(cal.gain_sigma)):
        raise ConfigError("calibrate.gain_sigma", cal.gain_sigma, "must be > 0")
    for key, sigma in plain(cal.spread).items():
        if not (isinstance(sigma, (int, float)) and sigma > 0 and math.isfinite(sigma)):
            raise ConfigError(f"calibrate.spread.{key}", sigma, "must be a number > 0")
    for key in plain(cal.fit):
        if key not in cal.spread:
            raise ConfigError("calibrate.fit", plain(cal.fit), f"{key} has no calibrate.spread")
    if cal.rounds < 1:
        raise ConfigError("calibrate.rounds", cal.rounds, "must be >= 1")
    if cal.known < 0:
        raise ConfigError("calibrate.known", cal.known, "must be >= 0")
    if cal.profile < 0:
        raise ConfigError("calibrate.profile", cal.profile, "must be >= 0")
    if cal.known and not (cal.enabled and cfg.method == "lattice"):
        raise ConfigError(
            "calibrate.known", cal.known, "needs method=lattice and calibrate.enabled=true"
        )
    if cal.known and not cal.fit:
        raise ConfigError("calibrate.known", cal.known, "needs calibrate.fit keys to fit")
    geo = plain(cfg.geometry.candidates)
    if geo and cfg.method != "lattice":
        raise ConfigError("geometry.candidates", geo, "only with method=lattice")
    if geo and not all(math.isfinite(v) for v in geo):
        raise ConfigError("geometry.candidates", geo, "must be finite numbers")
    ckpt = Path(cfg.run_dir) / "checkpoints" / f"{cfg.checkpoint}.pt"
    if cfg.method == "model" and not ckpt.is_file():
        raise ConfigError("checkpoint", cfg.checkpoint, f"{ckpt} does not exist")
    if cfg.targets and not Path(cfg.targets).is_file():
        raise ConfigError("targets", cfg.targets, "no such file (a JSON object name -> 0/1 rows)")
    if cfg.targets and cfg.corpus_dir:
        raise ConfigError("targets", cfg.targets, "give targets= or corpus_dir=, not both")
    if cfg.corpus_dir and not (Path(cfg.corpus_dir) / "manifest.json").is_file():
        raise ConfigError("corpus_dir", cfg.corpus_dir, "holds no manifest.json (no corpus)")
    if cfg.split not in ("train", "val", "test"):
        raise ConfigError("split", cfg.split, "choose one of ['train', 'val', 'test']")
    for key in (
        "limit",
        "figure",
        "warmup",
        "threads",
        "solver.rel_lambda",
        "solver.rtol",
        "solver.rel_mu",
    ):
        _positive(cfg, key, allow_zero=True)
    for key in ("fps_iters", "solver.iterations", "solver.tv_iterations"):
        _positive(cfg, key)
    if not 0 < cfg.solver.relaxation <= 2:
        raise ConfigError("solver.relaxation", cfg.solver.relaxation, "must lie in (0, 2]")
    size = plain(cfg.metric_size)
    if size and (len(size) != 2 or min(size) <= 0):
        raise ConfigError("metric_size", size, "needs [] or (H, W) > 0")


def register_train_configs() -> None:
    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainConfig)
    cs.store(name="eval_schema", node=EvalConfig)
    cs.store(group="model", name="schema", node=ModelConfig)
    cs.store(group="loss", name="schema", node=LossConfig)
    cs.store(group="optim", name="schema", node=OptimConfig)
    cs.store(group="data", name="schema", node=DataConfig)


def compose(overrides: list[str] | tuple[str, ...] = (), config_name: str = "train") -> DictConfig:
    """The validated config ``nlos-train <overrides>`` (``config_name="eval"``: ``nlos-eval``)
    would run (no Hydra node)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    register_train_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(version_base="1.3", config_dir=CONF_DIR):
        if config_name == "eval":
            from nlos_learn.assumption import assume_overrides

            overrides = assume_overrides(overrides)
        cfg = hydra_compose(config_name=config_name, overrides=list(overrides))
    with open_dict(cfg):
        cfg.pop("hydra", None)
    (validate_eval if config_name == "eval" else validate_train)(cfg)
    return cfg


def _positive(cfg: DictConfig, key: str, allow_zero: bool = False) -> None:
    v = OmegaConf.select(cfg, key)
    if not (v >= 0 if allow_zero else v > 0) or not math.isfinite(v):
        raise ConfigError(key, v, "must be >= 0" if allow_zero else "must be > 0")


def validate_train(cfg: DictConfig) -> None:
    """Check a composed train config; raise :class:`ConfigError` on the first bad value."""
    m = cfg.model
    for key in ("model.depth", "model.base", "model.cap", "train.epochs", "train.batch_size"):
        _positive(cfg, key)
    for key in ("model.hidden", "model.layers", "model.prior_var"):
        _positive(cfg, key)
    if m.name != SUBSPACE and m.depth < N_SCALES:
        raise ConfigError("model.depth", m.depth, f"needs >= {N_SCALES} (three prediction heads)")
    if m.head not in HEADS:
        raise ConfigError("model.head", m.head, f"choose one of {list(HEADS)}")
    if not 0 <= m.dropout < 1:
        raise ConfigError("model.dropout", m.dropout, "must lie in [0, 1)")
    if m.resolution is not None:
        res = plain(m.resolution)
        if len(res) != 2 or any(v % 2**m.depth for v in res) or min(res) <= 0:
            raise ConfigError(
                "model.resolution", res, f"needs (H, W), multiples of 2^depth = {2**m.depth}"
            )
    if m.spots is not None and m.spots <= 0:
        raise ConfigError("model.spots", m.spots, "must be > 0")
    if m.front not in FRONTS:
        raise ConfigError("model.front", m.front, f"choose one of {list(FRONTS)}")
    if m.front != "none" and m.name == SUBSPACE:
        raise ConfigError("model.front", m.front, "the SubspaceMLP has its own (use none)")
    if m.front_fit < 2:
        raise ConfigError("model.front_fit", m.front_fit, "needs >= 2 training items")
    _positive(cfg, "model.latent")
    _positive(cfg, "model.latent_weight", allow_zero=True)
    if m.name == NLOS_OT and m.ae_epochs < 1:
        raise ConfigError("model.ae_epochs", m.ae_epochs, "nlos_ot needs >= 1 autoencoder epoch")
    _positive(cfg, "model.ae_epochs", allow_zero=True)
    for key in ("loss.gamma", "loss.beta"):
        w = plain(OmegaConf.select(cfg, key))
        if len(w) != N_SCALES or min(w) < 0:
            raise ConfigError(key, w, f"needs {N_SCALES} weights >= 0, coarse to fine")
    for key in (
        "loss.alpha",
        "optim.decay",
        "optim.weight_decay",
        "train.patience",
        "train.min_delta",
    ):
        _positive(cfg, key, allow_zero=True)
    for key in ("loss.data_range", "loss.sigma", "optim.lr"):
        _positive(cfg, key)
    betas = plain(cfg.optim.betas)
    if len(betas) != 2 or not all(0 <= b < 1 for b in betas):
        raise ConfigError("optim.betas", betas, "needs two values in [0, 1)")
    d = cfg.data
    if d.source not in ("corpus", "stream"):
        raise ConfigError("data.source", d.source, "choose one of ['corpus', 'stream']")
    if d.source == "corpus" and not d.corpus_dir:
        raise ConfigError("data.corpus_dir", d.corpus_dir, "data.source=corpus needs a directory")
    if d.source == "corpus" and not (Path(d.corpus_dir) / "manifest.json").is_file():
        raise ConfigError("data.corpus_dir", d.corpus_dir, "holds no manifest.json (no corpus)")
    for key in ("data.limit_train", "data.limit_val", "data.workers", "train.threads"):
        _positive(cfg, key, allow_zero=True)
    if cfg.train.device != "cpu" and not cfg.train.device.startswith("cuda"):
        raise ConfigError("train.device", cfg.train.device, "choose 'cpu' or 'cuda[:k]'")


@dataclass
class BoundParams(SamplerConfig):
    """``bound`` node of ``nlos-bound``: the test targets, the sampler, the scoring."""

    targets: int = 40  # the first n samples of the corpus's test split
    metric_size: list[int] = field(default_factory=lambda: [256, 256])  # scored like nlos-eval
    out_dir: str = ""  # default: the Hydra run directory


@dataclass
class BoundConfig(GenerateConfig):
    """Top-level config of ``nlos-bound``: a corpus config (nlos-generate's groups, typed as
    there) and the bound's parameters."""

    bound: BoundParams = field(default_factory=BoundParams)


def register_bound_configs() -> None:
    register_generate_configs()
    ConfigStore.instance().store(name="bound_schema", node=BoundConfig)


ENGINES = ("lattice", "tempering")


def validate_sampler(cfg: DictConfig, node: str, cells=None) -> None:
    """Check a :class:`SamplerConfig` node (``bound`` or ``posterior``)."""
    b = cfg[node]
    if b.engine not in ENGINES:
        raise ConfigError(f"{node}.engine", b.engine, f"choose one of {list(ENGINES)}")
    for key in ("lam", "max_nodes", "max_states"):
        _positive(cfg, f"{node}.{key}")
    _positive(cfg, f"{node}.spread", allow_zero=True)
    if b.counts not in ("prior", "any"):
        raise ConfigError(f"{node}.counts", b.counts, "choose one of ['prior', 'any']")
    for key in ("sweeps", "temperatures", "groups"):
        _positive(cfg, f"{node}.{key}")
    for key in ("burn", "block", "block_every"):
        _positive(cfg, f"{node}.{key}", allow_zero=True)
    if b.burn >= b.sweeps:
        raise ConfigError(f"{node}.burn", b.burn, f"must be < {node}.sweeps={b.sweeps}")
    if b.groups < 2:
        raise ConfigError(f"{node}.groups", b.groups, "needs >= 2 (R-hat compares groups)")
    if not 0 < b.beta_min < 1:
        raise ConfigError(f"{node}.beta_min", b.beta_min, "must lie in (0, 1)")
    if b.block > 4:
        raise ConfigError(f"{node}.block", b.block, "2^(block^2) configurations: use <= 4")
    if cells is not None and b.block and b.block > min(cells):
        raise ConfigError(f"{node}.block", b.block, f"exceeds the {cells} cell grid")


def validate_bound(cfg: DictConfig) -> None:
    """Check a bound config: the corpus part as nlos-generate does, then the bound node."""
    from nlos_render.corpus.config import validate_generate

    validate_generate(cfg)
    _positive(cfg, "bound.targets")
    cells = [int(v) for v in cfg.scene.target.cells]
    validate_sampler(cfg, "bound", cells)
    b = cfg.bound
    size = plain(b.metric_size)
    if len(size) != 2 or min(size) <= 0 or size[0] % cells[0] or size[1] % cells[1]:
        raise ConfigError("bound.metric_size", size, f"needs (H, W), multiples of {cells}")
    if cfg.target.kind != "units":
        raise ConfigError("target", str(cfg.target.kind), "the Bayes reference needs target=units")
    if not cfg.noise.enabled:
        raise ConfigError("noise", "none", "the bound needs a noise model")
    orders = int(cfg.transport.get("orders", 0))
    if orders not in (0, -1):
        raise ConfigError("transport.orders", orders, "the bound takes 0 or -1 (every order)")
    if orders and b.engine != "lattice":
        raise ConfigError(
            "bound.engine", b.engine, "under transport.orders=-1 the bound decodes by lattice"
        )
