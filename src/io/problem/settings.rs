//! The per-muscle maps of a problem file's resolver section (weights, recruitment, limits,
//! keyed by muscle name or `*`).

use super::checks::{names, Ctx};
use crate::error::FieldError;
use crate::error::Result;
use crate::math::DVec;
use crate::model::{Model, MuscleLimits, ALL_MUSCLES};
use crate::resolver::ResolverSettings;
use std::collections::BTreeMap;

/// A per-muscle value from a map keyed by muscle name or `*` (every muscle; a named key
/// overrides it); `default` for muscles not given.
pub(super) fn per_muscle(
    cx: &Ctx,
    model: &Model,
    field: &str,
    map: &BTreeMap<String, f64>,
    default: f64,
    check: fn(f64) -> bool,
    rule: &str,
) -> Result<DVec> {
    let mut v = DVec::from_element(model.n_muscles(), default);
    let ordered = map.iter().filter(|(k, _)| *k == ALL_MUSCLES).chain(map.iter().filter(|(k, _)| *k != ALL_MUSCLES));
    for (name, x) in ordered {
        if !check(*x) {
            return Err(cx.err(format!("{field}.{name}"), format!("{rule}, got {}", crate::io::numfmt::readable(*x))));
        }
        if name == ALL_MUSCLES {
            v.fill(*x);
        } else {
            v[muscle_of(cx, model, field, name)?] = *x;
        }
    }
    Ok(v)
}

pub(super) fn muscle_of(cx: &Ctx, model: &Model, field: &str, name: &str) -> Result<usize> {
    model.muscle_index(name).ok_or_else(|| {
        cx.err(
            format!("{field}.{name}"),
            format!("unknown muscle `{name}` (known: *, {})", names(model.muscles.iter().map(|m| &m.name))),
        )
    })
}

pub(super) fn resolver_vectors(
    cx: &Ctx,
    model: &Model,
    r: &ResolverSettings,
) -> Result<(DVec, DVec, Vec<MuscleLimits>)> {
    let w = per_muscle(
        cx,
        model,
        "resolver.weights",
        &r.weights,
        1.0,
        crate::math::usable_gain,
        "weights must be positive and finite, at least 1e-150 (their reciprocals must stay finite)",
    )?;
    let c = per_muscle(
        cx,
        model,
        "resolver.recruitment",
        &r.recruitment,
        0.0,
        |x| x.is_finite() && x >= 0.0,
        "recruitment terms must be finite and ≥ 0",
    )?;
    let field = "resolver.muscle_limits";
    let star = r.muscle_limits.get(ALL_MUSCLES).cloned().unwrap_or_default();
    // Every entry alone on the global limits, so that an error names the entry that broke a rule.
    for (name, patch) in &r.muscle_limits {
        if name != ALL_MUSCLES {
            muscle_of(cx, model, field, name)?;
        }
        patch.apply(&r.limits).validate().map_err(|e| e.within(&format!("{field}.{name}")).in_file(cx.path))?;
    }
    let mut limits = Vec::with_capacity(model.n_muscles());
    for mu in &model.muscles {
        let patch = match r.muscle_limits.get(&mu.name) {
            Some(own) => star.overlay(own),
            None => star.clone(),
        };
        let l = patch.apply(&r.limits);
        l.validate().map_err(|FieldError { field: f, reason: why }| {
            cx.err(format!("{field}.{}.{f}", mu.name), format!("{why} (with `*` applied)"))
        })?;
        limits.push(l);
    }
    Ok((w, c, limits))
}
