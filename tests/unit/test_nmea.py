"""NMEA 0183 GGA/RMC/VTG logs read as GNSS data."""

import numpy as np
import pytest

from insproc.errors import DataError
from insproc.io.csv import read_gnss


def _cs(body: str) -> str:
    c = 0
    for ch in body:
        c ^= ord(ch)
    return f"${body}*{c:02X}"


def _write(tmp_path, sentences, name="log.nmea"):
    p = tmp_path / name
    p.write_text("\n".join(sentences) + "\n")
    return p


def test_gga_with_rmc(tmp_path):
    p = _write(tmp_path, [
        _cs("GPRMC,193418.50,A,4005.7976,N,10508.8469,W,10.000,90.0,080725,,,A"),
        _cs("GNGGA,193418.50,4005.7976,N,10508.8469,W,4,21,0.6,1617.500,M,-16.026,M,1.0,0000"),
        _cs("GPRMC,193418.75,A,4005.7977,N,10508.8460,W,10.000,45.0,080725,,,A"),
        _cs("GNGGA,193418.75,4005.7977,N,10508.8460,W,5,20,0.7,1617.600,M,-16.026,M,1.0,0000"),
        "$GNGGA,193419.00,4005.7977,N,10508.8460,W,1,20,0.7,1617.600,M,-16.026,M,1.0,0000*00",  # bad checksum
        _cs("GNGGA,193419.25,4005.7977,N,10508.8460,W,0,00,99,,M,,M,,"),                   # no fix
    ])
    g = read_gnss(p)
    # 2025-07-08 19:34:18.50 UTC = GPS week 2374, 243276.5 s (+18 s leap)
    assert g.time.tolist() == [243276.5, 243276.75]
    assert np.degrees(g.L_a[0]) == pytest.approx(40 + 5.7976 / 60, abs=1e-12)
    assert np.degrees(g.lambda_a[0]) == pytest.approx(-(105 + 8.8469 / 60), abs=1e-12)
    assert g.h_a[0] == pytest.approx(1617.5 - 16.026)
    assert g.fix.tolist() == [4.0, 5.0] and g.num_sats.tolist() == [21.0, 20.0]
    np.testing.assert_allclose(g.v_ea_n[0, :2], [0.0, 10 * 1852 / 3600], atol=1e-12)
    np.testing.assert_allclose(g.v_ea_n[1, :2], np.array([1, 1]) * 10 * 1852 / 3600 / np.sqrt(2))
    assert np.isnan(g.v_ea_n[0, 2])


def test_vtg_and_no_date(tmp_path):
    gga = _cs("GPGGA,000001.00,5130.0000,N,00006.0000,W,2,9,1.0,45.0,M,47.0,M,,")
    p = _write(tmp_path, [gga, _cs("GPVTG,30.0,T,,M,5.0,N,9.26,K,A")])
    with pytest.raises(DataError, match="no date"):
        read_gnss(p)
    from datetime import date

    from insproc.io.nmea import read_nmea

    g = read_nmea(p, date=date(2025, 6, 1))
    assert g.fix[0] == 2.0 and g.h_a[0] == pytest.approx(92.0)
    assert np.hypot(*g.v_ea_n[0, :2]) == pytest.approx(9.26 / 3.6)


def test_malformed_and_empty(tmp_path):
    with pytest.raises(DataError) as err:
        read_gnss(_write(tmp_path, [_cs("GPGGA,000001.00,51x0.0000,N,00006.0000,W,1,9,1.0,45.0,M,47.0,M,,")],
                         name="bad.nmea"))
    assert "bad.nmea:1" in str(err.value)
    with pytest.raises(DataError, match="no GGA"):
        read_gnss(_write(tmp_path, ["hello"], name="empty.nmea"))
