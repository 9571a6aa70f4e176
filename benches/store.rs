//! The result store's cost per piece: one durable commit (WAL, `synchronous = FULL`, so one
//! fsync) and one recorded acknowledge, on a file in the system's temp directory. This is what
//! the worker pays before a result becomes visible, and the server before it answers an ack.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use treadgauge::line::{LineEvent, PieceReport, Published};
use treadgauge::measurand::PerMeasurand;
use treadgauge::store::{Evidence, Provenance, ResultStore, StoredResult};
use treadgauge::verdict::Recipe;

fn result(seq: u16) -> StoredResult {
    StoredResult {
        published: Published {
            seq,
            piece_no: u32::from(seq),
            piece_tag: 0,
            report: PieceReport {
                pass: true,
                valid: true,
                quality: 900,
                recipe_id: 1,
                ..PieceReport::default()
            },
        },
        recipe: Some(Recipe::nominal(150.0, 37.0, 26.0)),
        buffered: true,
        frames_used: 8,
        spread_mm: PerMeasurand::from_array([Some(0.1); 3]),
        provenance: Provenance::default(),
        evidence: Evidence::default(),
    }
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("tempdir");
    let (mut store, _) =
        ResultStore::open(&dir.path().join("bench.db"), "bench", 32).expect("store");
    let mut seq = 0u16;
    let mut group = c.benchmark_group("store");
    group.measurement_time(Duration::from_secs(5));
    group.bench_function("commit_result", |b| {
        b.iter(|| {
            seq = seq % u16::MAX + 1;
            black_box(store.commit_result(&result(seq)).expect("commit"))
        })
    });
    group.bench_function("commit_and_acknowledge", |b| {
        b.iter(|| {
            seq = seq % u16::MAX + 1;
            store.commit_result(&result(seq)).expect("commit");
            store
                .record(&[LineEvent::Acknowledged { seq }])
                .expect("ack")
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
