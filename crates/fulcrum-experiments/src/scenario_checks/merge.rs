//! The join of a sharded run's JUnit reports ([`junit_xml`]'s) into the report one machine
//! would have written.

use super::junit::attributes;
use super::*;

/// The join of a sharded run's JUnit reports.
#[derive(Debug, Clone)]
pub struct MergedJunit {
    /// The JUnit XML of the whole run (suites in the order of their scene files, as one machine
    /// writes them; no shard attributes).
    pub xml: Vec<u8>,
    /// A Markdown table of every case (a CI job summary).
    pub markdown: String,
    /// Every case's verdict, counted.
    pub tally: Tally,
    /// Scenes of the run.
    pub scenes: usize,
    /// Shards joined.
    pub shards: usize,
}

/// One scene's `<testsuite>`, as read.
struct Suite {
    file: String,
    name: String,
    time: f64,
    /// The element, start to end, to be written again as it was.
    events: Vec<quick_xml::events::Event<'static>>,
    /// Each case: its name, verdict and message.
    cases: Vec<(String, Verdict, String)>,
}

/// One shard's report.
struct ShardReport {
    shard: Shard,
    scenes: usize,
    run: String,
    suites: Vec<Suite>,
}

/// Joins the JUnit reports of `fulcrum test --shard K/N --junit …` for every K into the report
/// one machine would have written. Refuses, naming the file: a file that is not such a report
/// (or was cut short by a killed job), shards of different sizes or runs, a shard given twice or
/// missing, and a scene in two shards.
pub fn merge_junit(inputs: &[PathBuf]) -> Result<MergedJunit, ExperimentError> {
    let mut reports: Vec<(&Path, ShardReport)> = Vec::with_capacity(inputs.len());
    for p in inputs {
        reports.push((p, read_shard_report(p)?));
    }
    let Some((first_path, first)) = reports.first() else {
        return Err(ExperimentError::param(
            "test-merge",
            "no inputs",
            "the shards' JUnit reports",
        ));
    };
    let (count, scenes) = (first.shard.count, first.scenes);
    let mut seen: BTreeMap<usize, &Path> = BTreeMap::new();
    let mut files: BTreeMap<&str, &Path> = BTreeMap::new();
    for (p, r) in &reports {
        let at = p.display().to_string();
        same_run(&at, r, first_path, first)?;
        if let Some(other) = seen.insert(r.shard.index, p) {
            return Err(ExperimentError::param(
                &at,
                format!("shard {}/{count}", r.shard.index),
                &format!("each shard once (also {})", other.display()),
            ));
        }
        for s in &r.suites {
            if let Some(other) = files.insert(&s.file, p) {
                return Err(ExperimentError::param(
                    &at,
                    format!("scene {}", s.file),
                    &format!("in one shard only (also in {})", other.display()),
                ));
            }
        }
    }
    every_shard(count, &seen)?;
    if files.len() != scenes {
        return Err(ExperimentError::param(
            "test-merge",
            format!("{} scenes in the reports", files.len()),
            &format!("the {scenes} scenes the shards were cut from"),
        ));
    }
    let mut suites: Vec<Suite> = reports.into_iter().flat_map(|(_, r)| r.suites).collect();
    // As one machine orders them: by path, component by component.
    suites.sort_by(|a, b| Path::new(&a.file).cmp(Path::new(&b.file)));
    Ok(write_merged(suites, count))
}

/// A shard's report `r` (read from `at`) is of the run of the first one's: the same shard
/// count, scenes and run id.
fn same_run(
    at: &str,
    r: &ShardReport,
    first_path: &Path,
    first: &ShardReport,
) -> Result<(), ExperimentError> {
    let (count, scenes) = (first.shard.count, first.scenes);
    if (r.shard.count, r.scenes) != (count, scenes) {
        return Err(ExperimentError::param(
            at,
            format!(
                "shard {}/{} of {} scenes",
                r.shard.index, r.shard.count, r.scenes
            ),
            &format!(
                "a shard of N = {count} over {scenes} scenes, as {} (shards of one run)",
                first_path.display()
            ),
        ));
    }
    if r.run != first.run {
        return Err(ExperimentError::param(
            at,
            format!("run=\"{}\"", r.run),
            &format!(
                "run=\"{}\" as in {} (shards of one run: the same scene files, unchanged)",
                first.run,
                first_path.display()
            ),
        ));
    }
    Ok(())
}

/// Every shard 1 to `count` is among those `seen`: an error names the first five missing.
fn every_shard(count: usize, seen: &BTreeMap<usize, &Path>) -> Result<(), ExperimentError> {
    let missing = count - seen.len();
    if missing > 0 {
        let shown: Vec<String> = (1..=count)
            .filter(|k| !seen.contains_key(k))
            .take(5)
            .map(|k| format!("{k}/{count}"))
            .collect();
        return Err(ExperimentError::param(
            "test-merge",
            format!(
                "shard {}{} missing",
                shown.join(", "),
                if missing > 5 {
                    format!(" and {} more", missing - 5)
                } else {
                    String::new()
                }
            ),
            &format!("the reports of all {count} shards"),
        ));
    }
    Ok(())
}

fn write_merged(suites: Vec<Suite>, shards: usize) -> MergedJunit {
    let mut tally = Tally::default();
    for (_, v, _) in suites.iter().flat_map(|s| &s.cases) {
        match v {
            Verdict::Pass => tally.passed += 1,
            Verdict::Fail => tally.failed += 1,
            Verdict::Error => tally.errors += 1,
            Verdict::Skipped => tally.skipped += 1,
        }
    }
    MergedJunit {
        xml: merged_xml(&suites, &tally),
        markdown: merged_markdown(&suites, &tally, shards),
        tally,
        scenes: suites.len(),
        shards,
    }
}

/// The joined report's XML: the suites as they were read, their whitespace included; around
/// them the layout of `junit_xml` (two spaces a level).
fn merged_xml(suites: &[Suite], tally: &Tally) -> Vec<u8> {
    use quick_xml::Writer;
    use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};
    let time: f64 = suites.iter().map(|s| s.time).sum();
    let mut w = Writer::new(Vec::new());
    // Writing to a Vec cannot fail; an error here would be a broken invariant of quick-xml.
    let written: std::io::Result<()> = (|| {
        w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
        w.write_event(Event::Text(BytesText::from_escaped("\n")))?;
        let root = BytesStart::new("testsuites").with_attributes(attributes(&[
            ("name", "fulcrum test".to_string()),
            ("tests", tally.total().to_string()),
            ("failures", tally.failed.to_string()),
            ("errors", tally.errors.to_string()),
            ("skipped", tally.skipped.to_string()),
            ("time", format!("{time:.3}")),
        ]));
        if suites.is_empty() {
            w.write_event(Event::Empty(root))?;
            return Ok(());
        }
        w.write_event(Event::Start(root))?;
        for s in suites {
            w.write_event(Event::Text(BytesText::from_escaped("\n  ")))?;
            for e in &s.events {
                w.write_event(e.clone())?;
            }
        }
        w.write_event(Event::Text(BytesText::from_escaped("\n")))?;
        w.write_event(Event::End(BytesEnd::new("testsuites")))?;
        Ok(())
    })();
    if let Err(e) = written {
        unreachable!("writing XML into memory failed: {e}");
    }
    let mut xml = w.into_inner();
    xml.push(b'\n');
    xml
}

/// The joined report's Markdown table: the totals, then every case of every suite.
fn merged_markdown(suites: &[Suite], tally: &Tally, shards: usize) -> String {
    let mut markdown = format!(
        "## fulcrum test: {} of {} expectations passed in {} scenes ({shards} shards)\n\n",
        tally.passed,
        tally.total(),
        suites.len()
    );
    if tally.failed + tally.errors + tally.skipped > 0 {
        markdown.push_str(&format!(
            "{} failed, {} errors, {} skipped.\n\n",
            tally.failed, tally.errors, tally.skipped
        ));
    }
    markdown.push_str("| | scene | expectation | message |\n|---|---|---|---|\n");
    let cell = |text: &str| text.replace('|', "\\|").replace('\n', " ");
    for s in suites {
        for (name, v, message) in &s.cases {
            markdown.push_str(&format!(
                "| {} | {} | {} | {} |\n",
                v.mark(),
                cell(&s.name),
                cell(name),
                cell(message)
            ));
        }
    }
    markdown
}

/// An attribute's value, unescaped.
fn attr(e: &quick_xml::events::BytesStart<'_>, name: &str) -> Option<String> {
    e.attributes()
        .flatten()
        .find(|a| a.key.as_ref() == name.as_bytes())
        .and_then(|a| a.unescape_value().ok().map(|v| v.into_owned()))
}

/// A shard report's root: `<testsuites name="fulcrum test" shard="K/N" scenes="M">`, or what
/// is wrong with it.
fn shard_root(e: &quick_xml::events::BytesStart<'_>) -> Result<(Shard, usize, String), String> {
    if attr(e, "name").as_deref() != Some("fulcrum test") {
        return Err(format!(
            "<testsuites name=\"{}\">",
            attr(e, "name").unwrap_or_default()
        ));
    }
    let shard = attr(e, "shard")
        .ok_or_else(|| "a report without shard=\"K/N\" (of a run not sharded)".to_string())?;
    let shard = Shard::parse(&shard).map_err(|_| format!("shard=\"{shard}\""))?;
    let scenes = attr(e, "scenes")
        .and_then(|s| s.parse::<usize>().ok())
        .filter(|&n| n <= MAX_SCENES)
        .filter(|&n| n >= 1)
        .ok_or_else(|| "no scenes=\"M\" (1 to 10000) on <testsuites>".to_string())?;
    let run = attr(e, "run").ok_or_else(|| "no run=\"…\" on <testsuites>".to_string())?;
    Ok((shard, scenes, run))
}

/// A text piece of a message: text, CDATA, or a reference (`&lt;`, `&#60;`) resolved.
fn text_piece(event: &quick_xml::events::Event<'_>) -> String {
    use quick_xml::events::Event;
    match event {
        Event::Text(t) => t.decode().map(|d| d.into_owned()).unwrap_or_default(),
        Event::CData(t) => t.decode().map(|d| d.into_owned()).unwrap_or_default(),
        Event::GeneralRef(r) => match r.resolve_char_ref() {
            Ok(Some(c)) => c.to_string(),
            _ => r
                .decode()
                .ok()
                .and_then(|name| quick_xml::escape::resolve_predefined_entity(&name))
                .unwrap_or("")
                .to_owned(),
        },
        _ => String::new(),
    }
}

/// Reading one shard's report, event by event: depth 0 the root, 1 a scene's `<testsuite>`, 2 a
/// `<testcase>`, 3 its verdict or output.
#[derive(Default)]
struct ShardReader {
    root: Option<(Shard, usize, String)>,
    suites: Vec<Suite>,
    /// The suite being read, its events kept to be written again.
    open: Option<Suite>,
    /// The case being read: its name, verdict and message.
    case: Option<(String, Verdict, String)>,
    depth: usize,
}

impl ShardReader {
    /// A start (or empty) element; an error is what makes the file not a shard's report.
    fn start(&mut self, event: &quick_xml::events::Event<'_>) -> Result<(), String> {
        use quick_xml::events::Event;
        let (Event::Start(e) | Event::Empty(e)) = event else {
            return Ok(());
        };
        let tag = String::from_utf8_lossy(e.name().as_ref()).into_owned();
        match (self.depth, tag.as_str()) {
            (0, "testsuites") => self.root = Some(shard_root(e)?),
            (0, other) => return Err(format!("a root element <{other}>")),
            (1, "testsuite") => {
                self.open = Some(Suite {
                    file: attr(e, "file").unwrap_or_default(),
                    name: attr(e, "name").unwrap_or_default(),
                    time: attr(e, "time").and_then(|t| t.parse().ok()).unwrap_or(0.0),
                    events: Vec::new(),
                    cases: Vec::new(),
                })
            }
            (2, "testcase") => {
                self.case = Some((
                    attr(e, "name").unwrap_or_default(),
                    Verdict::Pass,
                    String::new(),
                ))
            }
            (3, kind) => {
                if let Some(c) = self.case.as_mut() {
                    c.1 = match kind {
                        "failure" => Verdict::Fail,
                        "error" => Verdict::Error,
                        "skipped" => Verdict::Skipped,
                        _ => c.1,
                    };
                    if let Some(m) = attr(e, "message") {
                        c.2 = m;
                    }
                }
            }
            _ => {}
        }
        self.keep(event);
        if matches!(event, Event::Start(_)) {
            self.depth += 1;
        } else if self.depth == 2 {
            // An empty <testcase/>: a case without output.
            self.close_case();
        }
        Ok(())
    }

    /// An end element; true when it closes the root.
    fn end(&mut self, event: &quick_xml::events::Event<'_>) -> bool {
        self.depth = self.depth.saturating_sub(1);
        self.keep(event);
        match self.depth {
            2 => self.close_case(),
            1 => self.suites.extend(self.open.take()),
            _ => {}
        }
        self.depth == 0
    }

    /// Text: kept, and the message of a passing case (its `<system-out>`, depth 4) grows.
    fn text(&mut self, event: &quick_xml::events::Event<'_>) {
        self.keep(event);
        let depth = self.depth;
        if let Some(c) = self
            .case
            .as_mut()
            .filter(|c| depth == 4 && c.1 == Verdict::Pass)
        {
            c.2.push_str(&text_piece(event));
        }
    }

    fn keep(&mut self, event: &quick_xml::events::Event<'_>) {
        if let Some(s) = self.open.as_mut() {
            s.events.push(event.clone().into_owned());
        }
    }

    fn close_case(&mut self) {
        if let (Some(s), Some(c)) = (self.open.as_mut(), self.case.take()) {
            s.cases.push(c);
        }
    }
}

/// Reads one shard's report (see [`merge_junit`]).
fn read_shard_report(path: &Path) -> Result<ShardReport, ExperimentError> {
    use quick_xml::Reader;
    use quick_xml::events::Event;
    let text = ExperimentError::read_text(path)?;
    let not_ours = |value: String| {
        ExperimentError::param(
            &path.display().to_string(),
            value,
            "the JUnit report of one shard of `fulcrum test --shard K/N --junit FILE`",
        )
    };
    // Text as it is (no trimming): the suites are written again byte for byte.
    let mut reader = Reader::from_str(&text);
    let mut r = ShardReader::default();
    loop {
        let event = reader.read_event().map_err(|e| {
            not_ours(format!(
                "XML that does not parse at byte {} ({e})",
                reader.error_position()
            ))
        })?;
        match &event {
            Event::Eof => break,
            Event::Start(_) | Event::Empty(_) => r.start(&event).map_err(not_ours)?,
            Event::End(_) => {
                if !r.end(&event) {
                    continue;
                }
                let Some((shard, scenes, run)) = r.root else {
                    return Err(not_ours("no <testsuites>".into()));
                };
                return Ok(ShardReport {
                    shard,
                    scenes,
                    run,
                    suites: r.suites,
                });
            }
            Event::Text(_) | Event::GeneralRef(_) | Event::CData(_) => r.text(&event),
            _ => {}
        }
    }
    Err(not_ours(if r.root.is_some() {
        "a report that ends before </testsuites> (cut short: a killed job, a full disk?)".into()
    } else {
        "no <testsuites>".into()
    }))
}
