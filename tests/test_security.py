"""The Ray address check: only loopback, private and link-local clusters unless asked (nothing connects)."""

from __future__ import annotations

import pytest

from agents import sweep
from baselines.distributed import check_ray_address


@pytest.mark.parametrize(
    "address",
    [
        "auto",
        "127.0.0.1",
        "127.0.0.1:6379",
        "localhost:6379",
        "ray://127.0.0.1:10001",
        "[::1]:6379",
        "10.1.2.3:6379",
        "172.16.0.9:6379",
        "192.168.1.20",
        "ray://192.168.1.20:10001",
        "169.254.10.1:6379",
        "[fd00::1]:6379",
        "[fe80::1]:6379",
    ],
)
def test_loopback_private_and_link_local_addresses_pass(address: str) -> None:
    check_ray_address(address)


@pytest.mark.parametrize("address", ["203.0.113.7:6379", "ray://198.51.100.2:10001", "8.8.8.8", "[2001:db8::1]:6379"])
def test_a_public_address_is_refused_unless_allowed(address: str) -> None:
    with pytest.raises(ValueError, match="is public.*--allow-public-ray"):
        check_ray_address(address)
    check_ray_address(address, allow_public=True)


@pytest.mark.parametrize(
    ("address", "message"), [("", "give 'auto'"), (":6379", "give 'auto'"), ("10.0.0.1:x", "port")]
)
def test_a_malformed_address_is_refused(address: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        check_ray_address(address, allow_public=True)


def test_the_sweep_refuses_a_public_address_before_starting_ray(tmp_path, capsys) -> None:
    out = tmp_path / "sweep"
    with pytest.raises(SystemExit) as info:
        sweep.main(["--address", "203.0.113.7:6379", "--out", str(out)])
    assert info.value.code == 2
    assert "--allow-public-ray" in capsys.readouterr().err
    assert not out.exists()
