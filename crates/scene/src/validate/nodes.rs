//! Nodes (the graph is a forest, references resolve, transforms are valid) and what nodes
//! carry: cameras and punctual lights.

use serde_json::Value;

use super::array;
use crate::context::Context;

/// Camera projections are well defined (glTF 2.0, 5.12-5.14).
pub(super) fn cameras(cx: &mut Context<'_>, value: &Value) {
    for (i, c) in array(value, "cameras").iter().enumerate() {
        let p = format!("/cameras/{i}");
        let num = |o: &Value, k: &str| o.get(k).and_then(Value::as_f64);
        if c.get("perspective").is_some() && c.get("orthographic").is_some() {
            cx.warnings.push(
                &p,
                "a camera has one of perspective and orthographic, not both",
            );
        }
        let mut bad = Vec::new();
        if let Some(o) = c.get("perspective") {
            let (near, far) = (num(o, "znear").unwrap_or(0.0), num(o, "zfar"));
            if far.is_some_and(|f| f <= near) {
                bad.push("zfar must be greater than znear");
            }
            if near <= 0.0 {
                bad.push("znear must be positive");
            }
            if num(o, "yfov").is_none_or(|y| y <= 0.0)
                || num(o, "aspectRatio").is_some_and(|a| a <= 0.0)
            {
                bad.push("yfov and aspectRatio must be positive");
            }
        }
        if let Some(o) = c.get("orthographic") {
            let (near, far) = (
                num(o, "znear").unwrap_or(0.0),
                num(o, "zfar").unwrap_or(0.0),
            );
            if far <= near || near < 0.0 {
                bad.push("zfar must be greater than znear, and znear not negative");
            }
            if num(o, "xmag") == Some(0.0) || num(o, "ymag") == Some(0.0) {
                bad.push("xmag and ymag must not be zero");
            }
        }
        if !bad.is_empty() {
            cx.warnings
                .push(&p, format!("{}; Kiln does not use cameras", bad.join("; ")));
        }
    }
}

/// The node graph is a forest: one parent at most, no cycles, scenes list root nodes only.
pub(super) fn nodes(cx: &mut Context<'_>, value: &Value) {
    let nodes = array(value, "nodes");
    let mut parents = vec![0usize; nodes.len()];
    for n in nodes {
        for c in array(n, "children").iter().filter_map(Value::as_u64) {
            if let Some(p) = parents.get_mut(c as usize) {
                *p += 1;
            }
        }
    }
    for (i, &p) in parents.iter().enumerate() {
        if p > 1 {
            cx.warnings.push(
                format!("/nodes/{i}"),
                format!("the node has {p} parents; glTF nodes form a tree (one parent at most)"),
            );
        }
    }
    // Nodes not reachable from a parentless node lie on, or under, a cycle.
    let mut reached = vec![false; nodes.len()];
    let mut stack: Vec<usize> = (0..nodes.len()).filter(|&i| parents[i] == 0).collect();
    while let Some(i) = stack.pop() {
        if std::mem::replace(&mut reached[i], true) {
            continue;
        }
        stack.extend(
            array(&nodes[i], "children")
                .iter()
                .filter_map(Value::as_u64)
                .map(|c| c as usize)
                .filter(|&c| c < nodes.len()),
        );
    }
    if let Some(i) = reached.iter().position(|r| !r) {
        cx.warnings.push(
            format!("/nodes/{i}"),
            "the node is part of (or below) a cycle of children",
        );
    }
    for (s, scene) in array(value, "scenes").iter().enumerate() {
        for (k, n) in array(scene, "nodes").iter().enumerate() {
            if n.as_u64()
                .and_then(|n| parents.get(n as usize))
                .is_some_and(|&p| p > 0)
            {
                cx.warnings.push(
                    format!("/scenes/{s}/nodes/{k}"),
                    "a scene lists a node that is another node's child; it must list root nodes",
                );
            }
        }
    }
}

/// KHR_lights_punctual: known types, `0 <= innerConeAngle < outerConeAngle <= pi/2`.
pub(super) fn lights(cx: &mut Context<'_>, value: &Value) {
    let Some(lights) = value
        .pointer("/extensions/KHR_lights_punctual/lights")
        .and_then(Value::as_array)
    else {
        return;
    };
    for (i, l) in lights.iter().enumerate() {
        let p = format!("/extensions/KHR_lights_punctual/lights/{i}");
        match l.get("type").and_then(Value::as_str) {
            Some("directional" | "point") => {}
            Some("spot") => {
                let inner = l
                    .pointer("/spot/innerConeAngle")
                    .and_then(Value::as_f64)
                    .unwrap_or(0.0);
                let outer = l
                    .pointer("/spot/outerConeAngle")
                    .and_then(Value::as_f64)
                    .unwrap_or(std::f64::consts::FRAC_PI_4);
                if !(0.0 <= inner && inner < outer && outer <= std::f64::consts::FRAC_PI_2) {
                    cx.warnings.push(
                        format!("{p}/spot"),
                        format!("cone angles inner {inner}, outer {outer} break 0 <= inner < outer <= pi/2; a baked light clamps them"),
                    );
                }
            }
            other => cx.warnings.push(
                format!("{p}/type"),
                format!(
                    "light type {} is unknown: the light is ignored",
                    other.map_or("(missing)".to_owned(), |t| format!("{t:?}"))
                ),
            ),
        }
    }
}
