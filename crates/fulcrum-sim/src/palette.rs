//! One colour per estimator label, the same in every plot and recording.

/// sRGB colour for an estimator or tip label. Refined outputs share their base estimator's hue,
/// darkened; unknown labels get a stable colour from a hash of the label.
pub fn color_for(label: &str) -> [u8; 3] {
    named_color(label).unwrap_or_else(|| {
        // FNV-1a: stable across runs and platforms.
        let h = label.bytes().fold(0xcbf29ce484222325u64, |h, b| {
            (h ^ b as u64).wrapping_mul(0x100000001b3)
        });
        [
            (h & 0xff) as u8 | 0x40,
            ((h >> 8) & 0xff) as u8 | 0x40,
            ((h >> 16) & 0xff) as u8 | 0x40,
        ]
    })
}

/// The colour of a label the palette knows (`truth`, `raw`, `filtered`, `ekf`, the Dong and
/// Ortmaier variants, each `+refined` darkened), `None` for any other.
pub fn named_color(label: &str) -> Option<[u8; 3]> {
    let (base, refined) = match label.strip_suffix(fulcrum_estimation::REFINED_SUFFIX) {
        Some(b) => (b, true),
        None => (label, false),
    };
    let c = match base {
        "truth" => [0, 0, 0],
        "raw" => [127, 127, 127],
        "filtered" => [188, 189, 34],
        "ekf" => [31, 119, 180],
        "dong10" => [255, 127, 14],
        "dong20" | "dong" => [44, 160, 44],
        "dong100" => [214, 39, 40],
        "ortmaier" => [148, 103, 189],
        _ => return None,
    };
    Some(if refined {
        c.map(|v| (v as u16 * 3 / 5) as u8)
    } else {
        c
    })
}

/// Distinct colours for the lines of one figure, in order: a known label keeps its own colour,
/// the others take the categorical palette (tab10) in turn, skipping colours already taken (a
/// hash of short labels such as `a`, `b`, `c` gives near-identical hues).
pub fn figure_colors<'a>(labels: impl IntoIterator<Item = &'a str>) -> Vec<[u8; 3]> {
    const TAB10: [[u8; 3]; 10] = [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
        [188, 189, 34],
        [23, 190, 207],
    ];
    let labels: Vec<&str> = labels.into_iter().collect();
    let named: Vec<Option<[u8; 3]>> = labels.iter().map(|l| named_color(l)).collect();
    let mut next = TAB10
        .iter()
        .copied()
        .filter(|c| !named.contains(&Some(*c)))
        .cycle();
    named
        .iter()
        .map(|n| n.unwrap_or_else(|| next.next().unwrap_or([0, 0, 0])))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refined_is_darker_and_labels_are_stable() {
        assert_eq!(color_for("ekf"), [31, 119, 180]);
        assert_eq!(color_for("ekf+refined"), [18, 71, 108]);
        assert_eq!(color_for("dong7"), color_for("dong7"));
        assert_ne!(color_for("dong7"), color_for("dong8"));
    }

    #[test]
    fn a_figures_lines_get_distinct_colours_and_known_labels_keep_theirs() {
        let c = figure_colors(["a", "b", "ekf", "c"]);
        assert_eq!(c[2], color_for("ekf"));
        // ekf's blue is taken: the unknown ones start at tab10's orange.
        assert_eq!(c[0], [255, 127, 14]);
        for i in 0..c.len() {
            for j in 0..i {
                assert_ne!(c[i], c[j], "lines {j} and {i}");
            }
        }
        // More lines than the palette: it cycles (64 lines at most are drawn).
        assert_eq!(figure_colors((0..30).map(|_| "x")).len(), 30);
    }
}
