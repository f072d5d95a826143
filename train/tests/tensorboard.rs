//! TensorBoard itself reads our event files back: tags, steps and values.
//! Needs the `tensorboard` Python package (`.ci/run` installs it).

use cat_train::tensorboard::EventWriter;
use std::process::Command;

#[test]
fn tensorboard_event_accumulator_reads_our_scalars() {
    let dir = tempfile::tempdir().unwrap();
    {
        let mut w = EventWriter::new(dir.path()).unwrap();
        for step in 0..50u64 {
            w.scalar(
                "charts/episodic_return",
                step as f32 * 0.5 - 3.0,
                step * 100,
            )
            .unwrap();
            w.scalar("losses/value_loss", 1.0 / (1.0 + step as f32), step * 100)
                .unwrap();
        }
    }
    let script = r#"
import sys
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
ea = EventAccumulator(sys.argv[1]); ea.Reload()
tags = sorted(ea.Tags()["scalars"])
print("TAGS", ",".join(tags))
for tag in tags:
    ev = ea.Scalars(tag)
    print("N", tag, len(ev))
    print("LAST", tag, ev[-1].step, repr(ev[-1].value))
    print("FIRST", tag, ev[0].step, repr(ev[0].value))
"#;
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(dir.path())
        .output()
        .expect("python3 must be installed");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "TensorBoard could not read the events (is it installed? `pip install tensorboard`):\n{stderr}"
    );
    assert!(
        stdout.contains("TAGS charts/episodic_return,losses/value_loss"),
        "{stdout}"
    );
    assert!(stdout.contains("N charts/episodic_return 50"), "{stdout}");
    assert!(
        stdout.contains("LAST charts/episodic_return 4900 21.5"),
        "{stdout}"
    );
    assert!(stdout.contains("FIRST losses/value_loss 0 1.0"), "{stdout}");
    assert!(
        stdout.contains("LAST losses/value_loss 4900 0.019999999552965164"),
        "{stdout}"
    );
}
