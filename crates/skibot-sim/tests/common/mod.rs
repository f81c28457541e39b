//! Helpers shared by the scenario-file tests: the leaves of a TOML document and a way to
//! change one.

/// Every leaf of a TOML value, with its dotted path (array items as `name[i]`).
pub fn leaves(v: &toml::Value, path: &str, out: &mut Vec<String>) {
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                leaves(x, &p, out);
            }
        }
        toml::Value::Array(a) if !a.is_empty() => {
            for (i, x) in a.iter().enumerate() {
                leaves(x, &format!("{path}[{i}]"), out);
            }
        }
        _ => out.push(path.to_string()),
    }
}

/// The leaf at `path` (as [`leaves`] names it, nested arrays as `name[i][j]`), to change.
pub fn leaf_mut<'a>(v: &'a mut toml::Value, path: &str) -> Option<&'a mut toml::Value> {
    let mut cur = v;
    for part in path.split('.') {
        let mut pieces = part.split('[');
        let name = pieces.next()?;
        cur = cur.as_table_mut()?.get_mut(name)?;
        for index in pieces {
            let i = index.strip_suffix(']')?.parse::<usize>().ok()?;
            cur = cur.as_array_mut()?.get_mut(i)?;
        }
    }
    Some(cur)
}
