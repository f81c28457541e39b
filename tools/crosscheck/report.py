"""What both cross-checks print: a failing case, and the summary with the verdict on the total
mass."""


def case_fails(i, errors, spec, ours, theirs, engine):
    """Whether case `i` exceeds a tolerance (`errors`: forward, inverse, com); prints it if so."""
    err_f, err_i, err_c = errors
    if err_f > spec["forward"] or err_i > spec["inverse"] or err_c > spec["com"]:
        print(f"case {i}: forward {err_f:.3e} inverse {err_i:.3e} com {err_c:.3e}")
        print(f"  ours qdd {list(ours)}\n  {engine} {list(theirs)}")
        return True
    return False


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
