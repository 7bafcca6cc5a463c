//! One machine-readable line per asserted oracle, collected by `tools/oracle_table.py` into
//! docs/oracles.md (`make oracles`): `ORACLE <id> <test> tol=<t> value=<v>` on stdout (shown
//! with `--nocapture`). Standalone: include with `#[path = "common/oracle.rs"] mod oracle;`.
#![allow(dead_code)]

/// Prints the ORACLE line of `id` measured by `test`: `value` is what the assertion compares
/// with `tol` (both in the units the test states; `tol` may be a range "a..b").
pub fn report(id: &str, test: &str, tol: impl std::fmt::Display, value: impl std::fmt::Display) {
    println!("ORACLE {id} {test} tol={tol} value={value}");
}

/// [`report`] for one row of a table test whose rows pass or fail on their own: the line
/// carries ` ok=true|false`, which docs/oracles.md shows instead of the test's outcome.
pub fn report_row(
    id: &str,
    test: &str,
    tol: impl std::fmt::Display,
    value: impl std::fmt::Display,
    ok: bool,
) {
    println!("ORACLE {id} {test} tol={tol} value={value} ok={ok}");
}
