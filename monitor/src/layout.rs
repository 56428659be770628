//! The Foxglove layout of a run: `assets/foxglove/hilbench.json` (the paper's two
//! joints) with its per-joint plots extended to the run's arm, written into the run
//! folder as `foxglove-layout.json`.

/// The shipped layout, for two joints.
const LAYOUT: &str = include_str!("../../assets/foxglove/hilbench.json");

/// The run folder's layout file.
pub const LAYOUT_FILE: &str = "foxglove-layout.json";

/// The layout for an arm of `joints` joints: two joints, the shipped one; otherwise each
/// plot's joint-1 paths (`...[0]`) once per joint, labels renumbered ("joint 1" ->
/// "joint 3"), the plot's other paths (no joint index) kept.
pub fn layout_for(joints: usize) -> serde_json::Value {
    let mut l: serde_json::Value = serde_json::from_str(LAYOUT).unwrap_or_default();
    if joints == 2 {
        return l;
    }
    let Some(panels) = l.get_mut("configById").and_then(|c| c.as_object_mut()) else { return l };
    for panel in panels.values_mut() {
        let Some(paths) = panel.get_mut("paths").and_then(|p| p.as_array_mut()) else { continue };
        let value = |p: &serde_json::Value| p["value"].as_str().unwrap_or_default().to_owned();
        let first: Vec<serde_json::Value> = paths.iter().filter(|p| value(p).contains("[0]")).cloned().collect();
        if first.is_empty() {
            continue;
        }
        let rest: Vec<serde_json::Value> = paths.iter().filter(|p| !value(p).contains('[')).cloned().collect();
        let mut out = Vec::new();
        for j in 0..joints {
            for p in &first {
                let mut c = p.clone();
                c["value"] = value(p).replace("[0]", &format!("[{j}]")).into();
                if let Some(label) = p["label"].as_str() {
                    c["label"] = label.replacen('1', &(j + 1).to_string(), 1).into();
                }
                out.push(c);
            }
        }
        out.extend(rest);
        *paths = out;
    }
    l
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_joint_gets_its_paths_and_two_joints_the_shipped_layout() {
        assert_eq!(layout_for(2), serde_json::from_str::<serde_json::Value>(LAYOUT).unwrap());
        let l = layout_for(7);
        let errors = l["configById"]["Plot!errors"]["paths"].as_array().unwrap();
        let values: Vec<&str> = errors.iter().map(|p| p["value"].as_str().unwrap()).collect();
        assert!(values.contains(&"/monitor/tracking.error_true_rad_s[6]"), "{values:?}");
        assert!(!values.iter().any(|v| v.contains("[7]")));
        assert_eq!(values.iter().filter(|v| v.contains("error_true_rad_s")).count(), 7);
        let labels: Vec<&str> = errors.iter().map(|p| p["label"].as_str().unwrap()).collect();
        assert!(labels.contains(&"joint 7 true"), "{labels:?}");
    }
}
