//! `rowslam bag info`: what a ROS 2 bag holds, and whether every message of a
//! known type decodes.

use std::path::PathBuf;

use clap::Subcommand;
use serde_json::json;

use crate::bag::Bag;

#[derive(Subcommand)]
pub enum BagCommand {
    /// Topics, types and message counts of an MCAP file or a rosbag2 folder.
    Info {
        path: PathBuf,
        /// Also decode every message of a known type (std_msgs/String,
        /// nav_msgs/Odometry, tf2_msgs/TFMessage,
        /// geometry_msgs/PoseWithCovarianceStamped) and count them.
        #[arg(long)]
        decode: bool,
        #[arg(long)]
        json: bool,
    },
}

pub fn run(command: BagCommand) -> anyhow::Result<()> {
    let BagCommand::Info { path, decode, json } = command;
    let bag = Bag::open(&path)?;
    let mut decoded = std::collections::BTreeMap::<String, usize>::new();
    if decode {
        for m in &bag.messages {
            if let Some(result) = bag.decode(m) {
                result?;
                *decoded.entry(m.topic.clone()).or_default() += 1;
            }
        }
    }
    let topics = bag.topics();
    let (first, last) = (
        bag.messages.first().map_or(0, |m| m.log_time),
        bag.messages.last().map_or(0, |m| m.log_time),
    );
    if json {
        println!(
            "{}",
            json!({
                "files": bag.files,
                "messages": bag.messages.len(),
                "duration_s": (last - first) as f64 * 1e-9,
                "topics": topics,
                "decoded": decoded,
            })
        );
    } else {
        println!(
            "{}: {} file(s), {} messages, {:.3} s",
            path.display(),
            bag.files.len(),
            bag.messages.len(),
            (last - first) as f64 * 1e-9
        );
        println!("| topic | type | encoding | messages | decoded |\n|---|---|---|---:|---:|");
        for (name, t) in &topics {
            let d = decoded.get(name).map_or("–".to_string(), |n| n.to_string());
            println!(
                "| {name} | {} | {} | {} | {d} |",
                t.type_name, t.encoding, t.count
            );
        }
    }
    Ok(())
}
