//! The JUnit XML report of `fulcrum test` (a shard's says which shard it is; `merge.rs` joins
//! the shards' reports).

use super::*;

/// XML 1.0 cannot hold most control characters, escaped or not.
fn xml_text(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() && !matches!(c, '\n' | '\t') {
                '\u{FFFD}'
            } else {
                c
            }
        })
        .collect()
}

pub(super) fn attributes<'a>(
    pairs: &'a [(&'a str, String)],
) -> impl Iterator<Item = (&'a str, &'a str)> {
    pairs.iter().map(|(k, v)| (*k, v.as_str()))
}

/// Where a shard's report belongs: written on its `<testsuites>` as `shard="K/N"` and
/// `scenes="M"` (the scenes of the whole run, before sharding), so [`merge_junit`] can tell a
/// missing or repeated shard, or shards of different runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JunitShard {
    /// This report's shard.
    pub shard: Shard,
    /// Scenes found over all shards.
    pub scenes: usize,
    /// The run's identity ([`scenes_id`]): shards of another set of scenes are not joined.
    pub run: String,
}

/// 16 hex digits of a SHA-256 of the scene files (their contents, in order), written on every
/// shard's report as `run="…"`.
pub fn scenes_id(scenes: &[PathBuf]) -> Result<String, ExperimentError> {
    let mut hash = crate::fingerprint::Fingerprint::default();
    for p in scenes {
        hash.piece(ExperimentError::read_text(p)?.as_bytes());
    }
    Ok(hash.hex())
}

/// The JUnit XML report: a `<testsuite>` per scene, a `<testcase>` per expectation (`run` for
/// a scene that could not run), the values in each failure's message; a shard's report says
/// which shard it is ([`JunitShard`]).
pub fn junit_xml(
    cases: &[ReportCase<'_>],
    results: &[SceneResult],
    shard: Option<JunitShard>,
) -> Vec<u8> {
    use quick_xml::Writer;
    use quick_xml::events::{BytesDecl, Event};
    let total = Tally::of(cases);
    let time: f64 = results.iter().map(|r| r.wall_clock).sum();
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    // Writing to a Vec cannot fail; an error here would be a broken invariant of quick-xml.
    let written: std::io::Result<()> = (|| {
        w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
        let mut root = vec![
            ("name", "fulcrum test".to_string()),
            ("tests", total.total().to_string()),
            ("failures", total.failed.to_string()),
            ("errors", total.errors.to_string()),
            ("skipped", total.skipped.to_string()),
            ("time", format!("{time:.3}")),
        ];
        if let Some(s) = &shard {
            root.push(("shard", format!("{}/{}", s.shard.index, s.shard.count)));
            root.push(("scenes", s.scenes.to_string()));
            root.push(("run", s.run.clone()));
        }
        w.create_element("testsuites")
            .with_attributes(attributes(&root))
            .write_inner_content(|w| {
                for r in results {
                    write_suite(w, r, cases)?;
                }
                Ok(())
            })?;
        Ok(())
    })();
    if let Err(e) = written {
        unreachable!("writing XML into memory failed: {e}");
    }
    let mut bytes = w.into_inner();
    bytes.push(b'\n');
    bytes
}

/// A scene's `<testsuite>`: its cases among `cases`, counted.
fn write_suite(
    w: &mut quick_xml::Writer<Vec<u8>>,
    r: &SceneResult,
    cases: &[ReportCase<'_>],
) -> std::io::Result<()> {
    let mine: Vec<&ReportCase<'_>> = cases.iter().filter(|c| std::ptr::eq(c.scene, r)).collect();
    let t = Tally::of(mine.iter().copied());
    let file = r.path.display().to_string();
    w.create_element("testsuite")
        .with_attributes(attributes(&[
            ("name", xml_text(&r.name)),
            ("tests", t.total().to_string()),
            ("failures", t.failed.to_string()),
            ("errors", t.errors.to_string()),
            ("skipped", t.skipped.to_string()),
            ("time", format!("{:.3}", r.wall_clock)),
            ("file", xml_text(&file)),
        ]))
        .write_inner_content(|w| {
            for c in &mine {
                write_case(w, c, &r.name, &file)?;
            }
            Ok(())
        })?;
    Ok(())
}

/// A `<testcase>` of scene `scene` (file `file`): its message as the output of a pass, or in
/// the failure, error or skip.
fn write_case(
    w: &mut quick_xml::Writer<Vec<u8>>,
    c: &ReportCase<'_>,
    scene: &str,
    file: &str,
) -> std::io::Result<()> {
    use quick_xml::events::BytesText;
    let case = w.create_element("testcase").with_attributes(attributes(&[
        ("name", xml_text(c.name())),
        ("classname", xml_text(scene)),
        ("file", xml_text(file)),
        ("time", "0".to_string()),
    ]));
    let message = xml_text(&c.message());
    match c.verdict() {
        Verdict::Pass => {
            case.write_inner_content(|w| {
                w.create_element("system-out")
                    .write_text_content(BytesText::new(&message))?;
                Ok(())
            })?;
        }
        v => {
            let (tag, kind) = match v {
                Verdict::Fail => ("failure", "expectation"),
                Verdict::Error => ("error", "run"),
                _ => ("skipped", "interrupted"),
            };
            case.write_inner_content(|w| {
                w.create_element(tag)
                    .with_attributes([("message", message.as_str()), ("type", kind)])
                    .write_text_content(BytesText::new(&message))?;
                Ok(())
            })?;
        }
    }
    Ok(())
}
