"""Verification: work-precision report (workprecision) and the Chung & Ooi benchmarks (chung_ooi)."""
