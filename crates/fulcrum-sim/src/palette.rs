//! One colour per estimator label, the same in every plot and recording.

/// sRGB colour for an estimator or tip label. Refined outputs share their base estimator's hue,
/// darkened; unknown labels get a stable colour from a hash of the label.
pub fn color_for(label: &str) -> [u8; 3] {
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
        other => {
            // FNV-1a: stable across runs and platforms.
            let h = other.bytes().fold(0xcbf29ce484222325u64, |h, b| {
                (h ^ b as u64).wrapping_mul(0x100000001b3)
            });
            [
                (h & 0xff) as u8 | 0x40,
                ((h >> 8) & 0xff) as u8 | 0x40,
                ((h >> 16) & 0xff) as u8 | 0x40,
            ]
        }
    };
    if refined {
        c.map(|v| (v as u16 * 3 / 5) as u8)
    } else {
        c
    }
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
}
