"""The four state encoders: one interface, the paper's beta, spatial points in pairs, a faithful hub format."""

import hashlib
import json
import os
import socket
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import huggingface_hub.constants
import pytest
import torch

from lerobot_staterep.encoders import (
    AutoEncoder,
    CheckpointError,
    HubUnreachableError,
    available_encoders,
    load_encoder,
    make_encoder,
    make_encoder_config,
)
from lerobot_staterep.encoders.sae import SpatialSoftmax
from lerobot_staterep.encoders.vae import VAE, BetaVAE

IMAGES = torch.randint(0, 256, (4, 3, 64, 64), dtype=torch.uint8)


def test_the_four_methods_are_registered_by_the_names_users_type():
    assert available_encoders() == ["ae", "vae", "beta_vae", "sae"]
    with pytest.raises(ValueError, match="unknown encoder type 'pca'; available: ae, vae, beta_vae, sae"):
        make_encoder_config("pca")


@pytest.mark.parametrize("encoder_type", ["ae", "vae", "beta_vae", "sae"])
@pytest.mark.parametrize("dim_z", [10, 50, 100])
def test_every_encoder_maps_images_to_dim_z_for_several_latent_sizes(encoder_type, dim_z):
    encoder = make_encoder(make_encoder_config(encoder_type, dim_z=dim_z)).eval()
    z = encoder.encode(IMAGES)
    assert z.shape == (4, dim_z)
    assert torch.equal(z, encoder.encode(IMAGES)), "encode must be deterministic"
    assert torch.allclose(z, encoder.encode(IMAGES.float() / 255), atol=1e-5), "uint8 and float inputs agree"
    assert encoder.decode(z).shape[0] == 4
    loss, logs = encoder.loss({"images": IMAGES})
    assert loss.ndim == 0 and torch.isfinite(loss) and "loss" in logs
    distribution = encoder.encode_distribution(IMAGES)
    if encoder_type in ("vae", "beta_vae"):
        mean, logvar = distribution
        assert mean.shape == logvar.shape == (4, dim_z)
        assert torch.equal(mean, z), "encode is the posterior mean"
    else:
        assert distribution is None


def test_beta_is_set_from_alpha_by_paper_eq_2():
    config = make_encoder_config("beta_vae", dim_z=10, alpha=0.02)
    assert config.beta == pytest.approx(0.02 * 64 * 64 * 3 / 10)
    small = make_encoder_config("beta_vae", dim_z=50, alpha=0.02, image_shape=(1, 32, 32))
    assert small.beta == pytest.approx(0.02 * 32 * 32 * 1 / 50)
    with pytest.raises(ValueError, match="alpha must be positive, got 0"):
        make_encoder_config("beta_vae", alpha=0)


def test_spatial_softmax_returns_the_image_position_of_each_feature_map():
    maps = torch.full((1, 2, 16, 16), -50.0)
    maps[0, 0, 0, 15] = 50.0  # top-right corner: x = +1, y = -1
    maps[0, 1, 8, 4] = 50.0
    points = SpatialSoftmax(16, 16)(maps)
    grid = torch.linspace(-1, 1, 16)
    assert torch.allclose(points[0], torch.tensor([1.0, -1.0, grid[4], grid[8]]), atol=1e-4)


def test_spatial_autoencoder_latents_are_image_coordinates_in_pairs():
    encoder = make_encoder(make_encoder_config("sae", dim_z=32))
    z = encoder.encode(IMAGES)
    assert z.shape == (4, 32) and z.view(4, 16, 2).shape == (4, 16, 2)
    assert z.abs().max() <= 1.0
    assert encoder.decode(z).shape == (4, 1, 32, 32), "a downsampled grayscale reconstruction"
    with pytest.raises(ValueError, match="must be even, got 11"):
        make_encoder_config("sae", dim_z=11)


def blob_image(row: int, column: int) -> torch.Tensor:
    """A bright 10x10 square centred at (row, column) on a plain grey background."""
    image = torch.full((1, 3, 64, 64), 60, dtype=torch.uint8)
    image[:, :, row - 5 : row + 5, column - 5 : column + 5] = 230
    return image


@pytest.mark.parametrize("seed", [0, 1])
def test_spatial_autoencoder_pairs_are_x_then_y_so_a_horizontal_move_changes_only_even_units(seed):
    torch.manual_seed(seed)
    encoder = make_encoder(make_encoder_config("sae", dim_z=16)).eval()  # random init: any conv filters
    with torch.no_grad():
        start = encoder.encode(blob_image(32, 28))
        moved_right = encoder.encode(blob_image(32, 36)) - start  # 8 px: two cells of the keypoint maps
        moved_down = encoder.encode(blob_image(40, 28)) - start
    x_change, y_change = moved_right.abs()[0, 0::2].sum(), moved_right.abs()[0, 1::2].sum()
    assert x_change > 100 * y_change, (x_change, y_change)
    x_change, y_change = moved_down.abs()[0, 0::2].sum(), moved_down.abs()[0, 1::2].sum()
    assert y_change > 100 * x_change, (x_change, y_change)


def test_spatial_autoencoder_smoothness_penalty_uses_neighbouring_frames():
    encoder = make_encoder(make_encoder_config("sae", dim_z=8, smoothness_weight=1.0))
    assert encoder.needs_neighbours
    _, logs = encoder.loss({"images": IMAGES, "prev_images": IMAGES.roll(1, 0), "next_images": IMAGES.roll(-1, 0)})
    assert logs["smoothness"] > 0


@pytest.mark.parametrize("encoder_type, cls", [("ae", AutoEncoder), ("vae", VAE), ("beta_vae", BetaVAE),
                                               ("sae", None)])  # fmt: skip
def test_save_and_load_round_trip_gives_identical_outputs_and_the_right_class(tmp_path, encoder_type, cls):
    encoder = make_encoder(make_encoder_config(encoder_type, dim_z=12)).eval()
    encoder.save_pretrained(tmp_path / "enc")
    assert {p.name for p in (tmp_path / "enc").iterdir()} >= {"config.json", "model.safetensors", "README.md"}
    loaded = load_encoder(tmp_path / "enc")
    assert type(loaded) is type(encoder) and (cls is None or type(loaded) is cls)
    assert torch.equal(loaded.encode(IMAGES), encoder.encode(IMAGES))
    assert type(encoder).from_pretrained(tmp_path / "enc").config == encoder.config
    assert not [p.name for p in tmp_path.iterdir() if p.name != "enc"], "no staging folder is left behind"
    saved = json.loads((tmp_path / "enc" / "config.json").read_text())
    assert saved["type"] == encoder_type
    if encoder_type == "beta_vae":
        assert saved["beta"] == pytest.approx(encoder.config.beta), "beta is reported in the saved config"


def test_model_card_names_method_latent_size_alpha_and_beta(tmp_path):
    encoder = make_encoder(make_encoder_config("beta_vae", dim_z=10, alpha=0.05))
    encoder.training_info = {"dataset_repo_id": "local/toy", "episodes": [0, 2], "embodiment": "human", "steps": 7,
                             "final_losses": {"loss": 1.5}}  # fmt: skip
    encoder.save_pretrained(tmp_path / "enc")
    card = (tmp_path / "enc" / "README.md").read_text()
    for text in ("beta_vae", "| latent size dim_z | 10 |", "| alpha | 0.05 |", "| beta | 61.44", "local/toy",
                 "[0, 2]", "human", "| training steps | 7 |", "1.5"):  # fmt: skip
        assert text in card


def test_images_of_another_shape_are_refused_naming_both_shapes(tmp_path):
    encoder = make_encoder(make_encoder_config("ae"))
    encoder.save_pretrained(tmp_path / "enc")
    loaded = load_encoder(tmp_path / "enc")
    with pytest.raises(ValueError, match=r"\(B, 3, 64, 64\).*got \(2, 3, 32, 32\)"):
        loaded.encode(torch.zeros(2, 3, 32, 32, dtype=torch.uint8))
    with pytest.raises(ValueError, match=r"got \(2, 1, 64, 64\)"):
        loaded.encode(torch.zeros(2, 1, 64, 64))


def test_missing_partial_or_corrupt_checkpoints_fail_clearly(tmp_path):
    with pytest.raises(CheckpointError, match="does not exist"):
        load_encoder(tmp_path / "nothing")
    encoder = make_encoder(make_encoder_config("vae"))
    encoder.save_pretrained(tmp_path / "enc")
    (tmp_path / "enc" / "model.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(CheckpointError, match="corrupt"):
        load_encoder(tmp_path / "enc")
    (tmp_path / "enc" / "model.safetensors").unlink()
    with pytest.raises(CheckpointError, match="no model.safetensors"):
        load_encoder(tmp_path / "enc")
    (tmp_path / "enc" / "config.json").write_text("{ not json")
    with pytest.raises(CheckpointError, match="corrupt"):
        load_encoder(tmp_path / "enc")
    (tmp_path / "enc" / "config.json").unlink()
    with pytest.raises(CheckpointError, match="no config.json"):
        load_encoder(tmp_path / "enc")


def test_weights_of_another_architecture_are_refused(tmp_path):
    make_encoder(make_encoder_config("ae", dim_z=10)).save_pretrained(tmp_path / "enc")
    config = json.loads((tmp_path / "enc" / "config.json").read_text())
    (tmp_path / "enc" / "config.json").write_text(json.dumps({**config, "dim_z": 20}))
    with pytest.raises(CheckpointError, match="do not match the config"):
        load_encoder(tmp_path / "enc")


def test_saving_stages_beside_the_target_with_permissions_from_the_umask(tmp_path):
    umask = os.umask(0o022)
    os.umask(umask)
    encoder = make_encoder(make_encoder_config("ae"))
    encoder.save_pretrained(tmp_path / "enc")
    encoder.save_pretrained(tmp_path / "enc")  # replacing a checkpoint also leaves nothing beside it
    assert [p.name for p in tmp_path.iterdir()] == ["enc"]
    assert (tmp_path / "enc").stat().st_mode & 0o777 == 0o777 & ~umask


class RefusingHub(BaseHTTPRequestHandler):
    """A hub that answers every request with 401, as the real one does for a bad token."""

    def refuse(self):
        body = b'{"error": "Invalid credentials in Authorization header"}'
        self.send_response(401)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    do_GET = do_POST = do_PUT = refuse

    def log_message(self, *args):
        pass


@pytest.fixture
def hub(monkeypatch):
    """``use(endpoint)`` points huggingface_hub at ``endpoint`` (online); it reads HF_ENDPOINT at import."""

    def use(endpoint: str) -> None:
        monkeypatch.setenv("HF_ENDPOINT", endpoint)
        monkeypatch.setenv("HF_HUB_OFFLINE", "0")
        monkeypatch.setattr(huggingface_hub.constants, "ENDPOINT", endpoint)
        monkeypatch.setattr(huggingface_hub.constants, "HUGGINGFACE_CO_URL_TEMPLATE",
                            endpoint + "/{repo_id}/resolve/{revision}/{filename}")  # fmt: skip
        monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_OFFLINE", False)

    return use


def checkpoint_digest(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()}


def test_an_offline_push_fails_clearly_and_leaves_the_checkpoint_untouched(tmp_path, monkeypatch):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_OFFLINE", True)
    encoder = make_encoder(make_encoder_config("sae", dim_z=8))
    encoder.save_pretrained(tmp_path / "enc")
    digest = checkpoint_digest(tmp_path / "enc")
    with pytest.raises(HubUnreachableError, match="could not push encoder to hub repo 'someone/sae'.*untouched"):
        encoder.push_to_hub("someone/sae")
    assert digest == checkpoint_digest(tmp_path / "enc")


def test_a_push_to_an_unreachable_hub_fails_clearly_and_leaves_the_checkpoint_untouched(tmp_path, hub):
    with socket.socket() as closed:  # bound but not listening: every connection is refused
        closed.bind(("127.0.0.1", 0))
        hub(f"http://127.0.0.1:{closed.getsockname()[1]}")
        encoder = make_encoder(make_encoder_config("ae"))
        encoder.save_pretrained(tmp_path / "enc")
        digest = checkpoint_digest(tmp_path / "enc")
        with pytest.raises(HubUnreachableError, match="'someone/ae': the Hugging Face Hub could not be reached "
                                                      r"\(ConnectError.*untouched"):  # fmt: skip
            encoder.push_to_hub("someone/ae")
    assert digest == checkpoint_digest(tmp_path / "enc")


def test_a_push_the_hub_refuses_says_authentication_failed(tmp_path, hub):
    server = ThreadingHTTPServer(("127.0.0.1", 0), RefusingHub)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        hub(f"http://127.0.0.1:{server.server_port}")
        with pytest.raises(HubUnreachableError, match=r"authentication failed \(HTTP 401\).*untouched"):
            make_encoder(make_encoder_config("ae")).push_to_hub("someone/ae", token="hf_not_a_token")
    finally:
        server.shutdown()
        server.server_close()


def test_loading_a_hub_repo_offline_raises_a_checkpoint_error_from_every_entry_point(monkeypatch):
    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_OFFLINE", True)
    with pytest.raises(CheckpointError, match="'someone/ae' is neither a local encoder folder nor a reachable hub"):
        load_encoder("someone/ae")
    with pytest.raises(CheckpointError, match="'someone/ae' is neither a local encoder folder nor a reachable hub"):
        AutoEncoder.from_pretrained("someone/ae")
