"""The summary both cross-checks print, and their verdict on the total mass."""


def finish(engine, version, cases, worst, total_mass):
    """Prints the worst differences against `engine`; returns the exit code (1 when the total
    masses differ)."""
    spec = cases["tolerances"]
    print(
        f"{engine} {version}: {len(cases['cases'])} states; "
        f"max |qdd - {engine}| {worst['forward']:.2e} (tol {spec['forward']:.0e}), "
        f"max |tau - {engine}| {worst['inverse']:.2e} (tol {spec['inverse']:.0e}), "
        f"max |com - {engine}| {worst['com']:.2e} m, total mass {total_mass:.12f} kg "
        f"(ours {cases['total_mass']:.12f})"
    )
    if abs(total_mass - cases["total_mass"]) > 1e-12:
        print(f"total mass differs by {abs(total_mass - cases['total_mass']):.3e} kg")
        return 1
    return 0
