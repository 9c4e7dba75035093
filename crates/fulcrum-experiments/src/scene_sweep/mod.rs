//! `fulcrum sweep`: one scene over a grid of parameters × seeds, headless and in parallel, into
//! one tidy CSV; `--shard K/N` runs a disjoint part of the same sweep on another machine and
//! [`merge_shards`] joins the parts into the file one machine would have written.
//!
//! A parameter is a dotted path into the scene as written in TOML (`body_wall.lateral.stiffness`,
//! `sensors.wrist_noise_std_deg`, `estimators.dong.0.buffer_len`, `virtual_wall.tip`). Every
//! point of the grid is built — path, type, range, and the world with its URDF — before anything
//! runs, so a typo fails in milliseconds with the path and the value in the message.
//!
//! Runs are numbered `point · seeds + seed_index`. Seed `k` is the same for every point (paired
//! comparisons: the same sensor noise at every setting), derived from the scene's seed. Finished
//! runs are appended to `<name>.partial.csv` as they end; at the end the rows are sorted by run
//! and written to `<name>.csv` (or `<name>-shard-K-of-N.csv`). `resume` keeps the finished runs
//! of an interrupted sweep and runs only the rest.

mod plan;
mod report;
mod run;
mod shards;
mod spec;

pub use plan::*;
pub use report::*;
pub use run::*;
pub use shards::*;
pub use spec::*;

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn set_arguments_parse_to_typed_values() {
        let p = SweptParameter::parse("a.b=1, 2.5,true,ekf+refined,\"x y\"").expect("parses");
        assert_eq!(p.path, "a.b");
        assert_eq!(
            p.values,
            vec![
                toml::Value::Integer(1),
                toml::Value::Float(2.5),
                toml::Value::Boolean(true),
                toml::Value::String("ekf+refined".into()),
                toml::Value::String("x y".into()),
            ]
        );
        assert!(SweptParameter::parse("no-equals").is_err());
        assert!(SweptParameter::parse("a=").is_err());
    }

    #[test]
    fn paths_reach_tables_and_arrays_and_integers_widen_to_floats() {
        let mut v: toml::Value =
            toml::from_str("x = 1.5\n[t]\nlist = [{ n = 3 }]\nname = \"a\"").expect("toml");
        let scene = Path::new("s.toml");
        set_path(&mut v, "x", &toml::Value::Integer(2), scene).expect("int to float");
        assert_eq!(v["x"], toml::Value::Float(2.0));
        set_path(&mut v, "t.list.0.n", &toml::Value::Integer(7), scene).expect("array");
        assert_eq!(v["t"]["list"][0]["n"], toml::Value::Integer(7));
        let e = set_path(&mut v, "t.list.1.n", &toml::Value::Integer(7), scene).expect_err("index");
        assert!(e.to_string().contains("t.list.1"), "{e}");
        let e = set_path(&mut v, "t.list.0.n", &toml::Value::Float(7.5), scene).expect_err("type");
        assert!(e.to_string().contains("an integer"), "{e}");
        let e = set_path(&mut v, "t", &toml::Value::Integer(1), scene).expect_err("table");
        assert!(e.to_string().contains("tables and arrays"), "{e}");
    }

    #[test]
    fn shards_partition_the_runs() {
        let shards: Vec<Shard> = (1..=4).map(|index| Shard { index, count: 4 }).collect();
        for run in 0..100 {
            assert_eq!(shards.iter().filter(|s| s.owns(run)).count(), 1);
        }
    }
}
