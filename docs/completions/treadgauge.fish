# Print an optspec for argparse to handle cmd's options that are independent of any subcommand.
function __fish_treadgauge_global_optspecs
    string join \n h/help V/version
end

function __fish_treadgauge_needs_command
    # Figure out if the current invocation already has a command.
    set -l cmd (commandline -opc)
    set -e cmd[1]
    argparse -s (__fish_treadgauge_global_optspecs) -- $cmd 2>/dev/null
    or return
    if set -q argv[1]
        # Also print the command, so this can be used to figure out what it is.
        echo $argv[1]
        return 1
    end
    return 0
end

function __fish_treadgauge_using_subcommand
    set -l cmd (__fish_treadgauge_needs_command)
    test -z "$cmd"
    and return 1
    contains -- $cmd[1] $argv
end

complete -c treadgauge -n "__fish_treadgauge_needs_command" -s h -l help -d 'Print help'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -s V -l version -d 'Print version'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "synth" -d 'Write a synthetic recording of an Astra Pro–like camera over a belt, with ground truth'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "measure" -d 'Measure every frame of a recording: a table (or JSON lines), a summary with the errors against ground truth where the recording has it, optional PLY dumps and a PNG report'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "gauge-study" -d 'A type-1 gauge study from a recording of a master of known size: per dimension n, mean, s, bias, Cg and Cgk against the recipe\'s grade-1 tolerance; piece-level too on a conveyor recording; optional JSON and PNG (run chart and histogram)'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "run" -d 'Run the service: acquisition, measurement, piece tracking, Modbus TCP for the PLC'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "check-scale" -d 'Measure gauge blocks of known thickness and derive the depth scale correction'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "teach-belt" -d 'Teach the empty belt from the configured recording: its plane and a downsampled cloud, for measurement and the drift watch (`belt_reference` in the configuration)'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "teach-master" -d 'Teach the gauge\'s residual systematic error from a recording of a master piece of known size at 5–10 poses; prints the terms and leave-one-pose-out residuals, writes MASTER.toml'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "eval-denoise" -d 'Add the paper\'s noise types to a depth frame, run the statistical filter, and print PSNR before and after (against the noise-free depth when synth wrote it)'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "calibrate" -d 'Calibrate one camera or a depth/colour pair from checkerboard images, with the paper\'s corner retention; writes the calibration file `measure --calibration` and `run` read'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "devices" -d 'List the OpenNI2 devices (URI, vendor, name, USB ids, depth modes)'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "record" -d 'Record frames from an OpenNI2 device, `Dummy` or an `.oni` file into a recording'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "fov" -d 'What the camera covers at a mounting distance (paper Eq. 11), one pixel\'s size on the belt and the depth step there'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "check-config" -d 'Check a configuration file (and the recipe and recording it names) without running'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "plc-status" -d 'Read a running daemon\'s diagnostics and result block over Modbus TCP and print them in words (or JSON), once or with --watch'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "opcua-cert" -d 'Make the OPC UA server\'s certificate and key in `opcua.pki_dir` now rather than at the first start (refuses to replace them without --force); prints the thumbprint'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "stats" -d 'Process capability from the results history: per dimension n, mean, s within and overall, Cp, Cpk, Pp, Ppk against the recipe\'s grade-1 limits, grade shares and the I-MR control chart; optional JSON and PNG charts'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "history" -d 'The results history of a store: filtered by time, recipe and verdict; a table, JSON lines or CSV'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "info" -d 'Summarise a recording (device, camera model, frames, depth statistics, truth) and check every frame of it'
complete -c treadgauge -n "__fish_treadgauge_needs_command" -f -a "help" -d 'Print this message or the help of the given subcommand(s)'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l mode -d 'Depth mode' -r -f -a "640x480\t'640×480 at up to 30 fps'
1280x1024\t'1280×1024 at up to 7 fps on the real sensor'"
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l frames -d 'Frames to write [default: 10 for a static scene; for --conveyor, until the last piece has left the view]' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l fps -d 'Frame rate; sets the timestamps (and the belt travel between frames)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l seed -d 'Seed of every random choice (scene layout, sensor noise); one seed, one recording' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l distance-mm -d 'Perpendicular distance from the camera to the belt, mm' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l tilt-x-deg -d 'Camera tilt about its x axis (image rows), degrees' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l tilt-y-deg -d 'Camera tilt about its y axis (image columns), degrees' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l camera-yaw-deg -d 'Turn of the belt\'s running direction from the image x axis, degrees (a camera mounted 5–10° turned avoids edges parallel to the pixel grid)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l hfov-deg -d 'Horizontal field of view of the depth camera, degrees; sets the focal length' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l length-mm -d 'Piece length (along the belt at zero yaw), mm' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l width-mm -d 'Piece width, mm' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l thickness-mm -d 'Piece thickness, mm' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l yaw-deg -d 'Piece turn from the belt\'s running direction, degrees' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l along-mm -d 'Static scene: the first piece\'s centre along the belt from the view centre, mm' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l across-mm -d 'The (first) piece\'s centre across the belt from the view centre, mm' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l pieces -d 'Number of pieces: in a static scene, extra pieces are placed at random free spots; on the conveyor, the length of the sequence' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l debris -d 'Crumbs of debris scattered on the belt (3–9 mm, 1–4 mm high)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l speed-mm-s -d 'Conveyor: belt speed, mm/s' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l gap-mm -d 'Conveyor: free belt between consecutive pieces, mm' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l size-sigma -d 'Conveyor: cut-to-cut size variation, standard deviation as a fraction of each dimension' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l yaw-jitter-deg -d 'Conveyor: largest random turn of a piece, degrees (uniform ±)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l across-jitter-mm -d 'Conveyor: largest random offset of a piece across the belt, mm (uniform ±)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l reject-every -d 'Conveyor: every n-th piece is made out of tolerance (too long, thin, narrow, thick in turn); 0 for none' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l ripple -d 'Conveyor: slow ripple of the belt\'s speed, a share of it (0.05: ±5 %)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l ripple-period-s -d 'Conveyor: period of the ripple, s' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l speed-jitter -d 'Conveyor: fast jitter of the belt\'s speed (periods 0.15–0.6 s), a share of it' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l baseline-mm -d 'IR projector to IR camera distance, mm' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l projector -d 'Side of the IR camera the projector is on (decides the shadow\'s side)' -r -f -a "right\t'Projector at +x (image right) of the IR camera: shadows fall left of blocks'
left\t'Projector at −x (image left): shadows fall right of blocks'"
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l disparity-noise-px -d 'Standard deviation of the disparity noise, pixels' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l subpixel -d 'Disparity quantisation steps per pixel (8 = 1/8 pixel); 0 turns quantisation off' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l unit-mm -d 'Millimetres per depth count: 1 (whole mm) or 0.1 (100 µm mode)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l dropout -d 'Share of pixels lost at random' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l edge-hole -d 'Probability that a pixel on a depth edge becomes a hole' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l edge-mix -d 'Probability that a surviving edge pixel reports a mixed (flying) depth' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l tilt-change-frame -d 'From this frame on the camera is tilted by a further --tilt-change-deg about its x axis (a bumped camera, for drift tests)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l tilt-change-deg -d 'The extra tilt from --tilt-change-frame on, degrees' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l distortion -d 'Lens distortion of the depth camera, `k1,k2,p1,p2,k3` (OpenCV\'s model): pixels are cast through the distorted lens and the manifest records the coefficients' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l depth-scale -d 'Scale error of the reported depth (1.01: every depth 1 % long), as a miscalibrated sensor' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l sensor -d 'The depth sensor: `rules` (artefacts by rule, the default) or `speckle` (depth by block matching a projected dot pattern; --disparity-noise-px, --dropout, --edge-hole and --edge-mix do not apply, its artefacts emerge)' -r -f -a "rules\t'Depth from disparity with noise, quantisation and edge artefacts by rule'
speckle\t'Depth by ZNCC block matching of a projected dot pattern: artefacts emerge'"
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l window -d 'Speckle: matching window side, pixels (odd, 3–31)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l albedo-belt -d 'Speckle: share of the projector\'s light the belt returns' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l albedo-rubber -d 'Speckle: share of the projector\'s light the rubber returns (black rubber: less than the belt)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l reference-mm -d 'Speckle: distance of the plane the reference image was recorded on, mm' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l min-score -d 'Speckle: lowest ZNCC score a match may have (lower: fewer holes, more wrong depths)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l uniqueness -d 'Speckle: a match is refused when another shift scores above this share of the best' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l extra-edge-px -d 'Inject a known systematic edge error: render every piece this many pixels (at its top face\'s distance) larger on the side --extra-edge-side faces, the truth unchanged (for testing `teach-master`)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l extra-edge-side -d 'The image side whose piece edge --extra-edge-px grows: right, left, up or down' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l tread -d 'Render profiled treads instead of slabs: `passenger` (220 mm base, 140 mm cap 16 mm thick with a 0.8 mm crown, 3.5 mm wings, 2.5 mm edges, ends skived at 25°); the width and thickness are the profile\'s, the length is --length-mm at the base. The truth of the profile goes into the manifest\'s pieces' -r -f -a "passenger\t'Issue #28\'s passenger tread'"
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l skive-deg -d 'With --tread: the ends\' angles from the belt, `LEAD,TRAIL` degrees (90: square cut)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l color-resolution -d '--color: the colour image\'s size, hd (1280×720) or vga (640×480)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l color-exposure-ms -d '--color: exposure time, ms (the belt smears by speed × exposure)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l color-belt-albedo -d '--color: diffuse reflectance of the belt (the rubber\'s is 0.045; near it, no contrast)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l color-jpeg-quality -d '--color: JPEG quality of the colour stream, 1–100; 0 for none' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l color-max-delay-ms -d '--color: largest delay of a colour frame after its depth frame, ms' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l color-miscal-deg -d '--color: error of the recorded depth→colour rotation, degrees (miscalibration)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l color-miscal-mm -d '--color: error of the recorded depth→colour translation, mm (miscalibration)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l preview -d 'Also write a false-colour PNG preview of one depth frame here' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l preview-frame -d 'Frame to preview [default: the first with a whole piece in view]' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l compression -d 'PNG compression of the recording\'s images' -r -f -a "fast\t'Fast, larger files'
balanced\t'The default balance'
high\t'Smallest files, slowest'"
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l conveyor -d 'Conveyor mode: the belt moves and carries the pieces through the view one after another'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l belt-mm -d 'Conveyor: write each frame\'s cumulative belt travel, mm, in a `belt_mm` index column (an encoder\'s reading)'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l no-shadow -d 'No projector shadow'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l ideal -d 'A perfect sensor: no noise, no quantisation, no artefacts (only the unit\'s rounding)'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l no-color -d 'Do not write colour images'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l color -d 'Colour from a camera as hard as a real one (its own lens and pose, LED bar, glints, moving texture, motion blur, noise, JPEG, 0–33 ms behind depth) instead of the plain registered shading'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l color-registered -d '--color: render on the depth camera\'s pixel grid (`registered_to_depth = true`)'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l true-depth -d 'Also write each frame\'s noise-free depth (exact ray cast, no artefacts) as a 16-bit PNG under `true_depth/`, named in a `true_depth` column, to score denoising against truth'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -l force -d 'Replace an existing recording in OUT'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand synth" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l config -d 'A daemon configuration (or a file holding only `[measure]` and the top-level `recipe`, `belt_reference` and `calibration`): measure as the daemon would, with its sensor model (`[measure.disparity]`, used instead of the recording\'s `[extra.sensor]`), ROI, running direction, thresholds, taught belt, calibration and recipe. Given on the command line, --recipe, --calibration, --roi, --sor, --baseline-mm (with --subpixel), --no-snap, --depth-scale and --depth-offset-mm override the file' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l master -d 'A master file from `treadgauge teach-master`: its correction of the gauge\'s systematic edge and thickness offsets is applied to every measurement (overrides the file\'s `[measure] master`). A master taught under other sensor facts or another image size is refused' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l recipe -d 'Recipe TOML (nominal dimensions and grades); without one, no pass/fail is given' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l calibration -d 'Calibration file (from `treadgauge calibrate`): its depth camera\'s intrinsics and distortion replace the recording\'s for deprojection' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l roi -d 'Region of interest in pixels: `x0,y0,x1,y1` (a rectangle, end exclusive) or a polygon `x,y;x,y;x,y;…`' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l dump -d 'Write the clouds of every stage of every frame as PLY files into this directory' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l report -d 'Write a PNG report of one frame here' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l report-frame -d 'Frame for the report [default: the first valid measurement]' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l sor -d 'Neighbour search of the statistical outlier removal [default: the configuration\'s, else grid]' -r -f -a "grid\t'Neighbours within a window of the pixel grid (fast; agrees with the k-d tree)'
kdtree\t'Neighbours from a k-d tree over all top points (the reference)'"
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l baseline-mm -d 'Depth sensor baseline, mm, for snapping depth onto disparity levels [default: with --config its `[measure.disparity]`, else the recording\'s `[extra.sensor]` when it has one; without either, no snapping, and a warning]' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l subpixel -d 'Disparity steps per pixel with --baseline-mm' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l depth-scale -d 'Depth correction from `check-scale`: reported / true depth [default: the configuration\'s, else 1]' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l depth-offset-mm -d 'Depth correction from `check-scale`: offset, mm [default: the configuration\'s, else 0]' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l json -d 'One JSON object per frame, one per line, instead of the table'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l pieces -d 'Follow the pieces as the daemon does and write one line per piece (JSON with --json) instead of one per frame: pieces longer than the view are joined from their frames by the belt\'s travel (`[belt]` of --config; by default the recording\'s `belt_mm` column when it has one, else estimated)'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l no-timings -d 'Leave the per-frame and per-stage times out (byte-identical output run to run)'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -l no-snap -d 'Do not snap depth onto disparity levels even when the recording describes its sensor'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand measure" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand gauge-study" -l master-mm -d 'The master\'s true size, `LENGTHxWIDTHxTHICKNESS` in mm (e.g. `200x150x25`)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand gauge-study" -l recipe -d 'The recipe: its nominal sizes give the tolerance widths T (by default 2 × SW1 = 4 % of nominal for length and width, 2 × ST1 = 7 % for thickness; see `--tolerance`)' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand gauge-study" -l tolerance -d 'The tolerance width T the indices are against: `grade1` (2 × SW1/ST1 of nominal, the usual convention for a type-1 study) or `recipe` (the width of the limits pass/fail uses: the recipe\'s required grade, or its `lower_mm`/`upper_mm`, which must then both be given)' -r -f -a "grade1\t'2 × the grade-1 band of nominal (SW1 ±2.0 %, ST1 ±3.5 %)'
recipe\t'The width of the recipe\'s own limits (its required grade, or its absolute limits)'"
complete -c treadgauge -n "__fish_treadgauge_using_subcommand gauge-study" -l config -d 'A daemon configuration (or a `[measure]`-only file), read as `measure --config` reads it: the study measures as the line does' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand gauge-study" -l master -d 'A master file from `treadgauge teach-master`: the study then judges the mastered gauge (overrides the configuration\'s `[measure] master`)' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand gauge-study" -l plot -d 'Write a PNG with each dimension\'s run chart and histogram and the tolerance lines, and the same picture as SVG beside it (FILE with the extension `.svg`)' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand gauge-study" -l json -d 'Print the study as one JSON object instead of the table'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand gauge-study" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand run" -l config -d 'The configuration file (see config/treadgauge.toml)' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand run" -l max-pieces -d 'Stop after publishing this many pieces' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand run" -l no-loop -d 'Do not start the replay again at its end; stop when it is measured'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand run" -s h -l help -d 'Print help'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand check-scale" -l block-mm -d 'The block\'s true thickness, mm' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand check-scale" -l block2 -d 'A recording of a second block, to check that the error is a scale' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand check-scale" -l block2-mm -d 'The second block\'s true thickness, mm' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand check-scale" -l belt-distance-mm -d 'The true perpendicular distance from the camera to the belt, mm, to derive an offset' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand check-scale" -l out -d 'Write the correction as a `[measure]` TOML fragment here' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand check-scale" -s h -l help -d 'Print help'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand teach-belt" -l config -d 'The configuration file (its [replay] recording and [measure] settings are used)' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand teach-belt" -l frames -d 'Empty-belt frames to use' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand teach-belt" -l out -d 'Where to write the reference' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand teach-belt" -s h -l help -d 'Print help'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand teach-master" -l master-mm -d 'The master\'s true size, measured by hand: `LxWxT` in mm, e.g. `200x150x25`' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand teach-master" -l config -d 'A daemon configuration whose `[measure]` section (sensor model, ROI, running direction, belt reference) is used [default: `measure`\'s defaults with the recording\'s sensor]' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand teach-master" -l out -d 'Where to write the master file' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand teach-master" -s h -l help -d 'Print help'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand eval-denoise" -l frame -d 'The frame to use' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand eval-denoise" -l seed -d 'Seed of the added noise' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand eval-denoise" -s h -l help -d 'Print help'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand calibrate" -l board -d 'Inner corners of the board, COLSxROWS' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand calibrate" -l square-mm -d 'Side of one square, mm' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand calibrate" -l images -d 'Images of one camera (a quoted glob, such as \'dir/*.png\')' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand calibrate" -l left -d 'The depth/IR camera\'s images of a pair (a quoted glob); matched to --right by sorted order' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand calibrate" -l right -d 'The colour camera\'s images of a pair (a quoted glob)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand calibrate" -l retention -d 'How the retention rate is found' -r -f -a "nsga\t'NSGA-II over (IR, stereo) with the paper\'s settings, checked by a dense scan'
scan\t'The dense scan of r alone'
off\t'Keep every corner'"
complete -c treadgauge -n "__fish_treadgauge_using_subcommand calibrate" -l select -d 'Which figure chooses the retention rate' -r -f -a "inliers\t'RMS on every corner but the full calibration\'s gross errors (held-out corners count)'
kept\t'The paper\'s RMS on the kept corners, which always prefers dropping more'"
complete -c treadgauge -n "__fish_treadgauge_using_subcommand calibrate" -l retention-step -d 'Grid step of the retention rate' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand calibrate" -l distortion -d 'Distortion coefficients to estimate: a list of k1,k2,p1,p2,k3, or none' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand calibrate" -l subpix-half-window -d 'Half-size of the sub-pixel refinement window, px (the window is 2n+1 wide)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand calibrate" -l seed -d 'NSGA-II seed' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand calibrate" -l plot -d 'Write the error-against-r and Pareto-front plot here (PNG)' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand calibrate" -l out -d 'Write the calibration file here (TOML), for `measure --calibration` and `run`' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand calibrate" -l json -d 'Print one JSON summary object instead of the text report'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand calibrate" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand devices" -l library -d 'The OpenNI2 library: Debian\'s by default, or the libOpenNI2.so of Orbbec\'s SDK' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand devices" -l abi -d 'The library\'s struct layout' -r -f -a "debian\t'Debian\'s OpenNI2 2.2'
orbbec\t'Orbbec\'s OpenNI2 SDK'"
complete -c treadgauge -n "__fish_treadgauge_using_subcommand devices" -l open -d 'Also open this URI (such as `Dummy` or an `.oni` file, which are not listed) and show it' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand devices" -l json -d 'One JSON object per device'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand devices" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand record" -l library -d 'The OpenNI2 library: Debian\'s by default, or the libOpenNI2.so of Orbbec\'s SDK' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand record" -l abi -d 'The library\'s struct layout' -r -f -a "debian\t'Debian\'s OpenNI2 2.2'
orbbec\t'Orbbec\'s OpenNI2 SDK'"
complete -c treadgauge -n "__fish_treadgauge_using_subcommand record" -l device -d 'Device URI: a listed device, `Dummy`, or an `.oni` file (played through OpenNI2\'s file driver); empty for any device' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand record" -l frames -d 'Stop after this many frames' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand record" -l seconds -d 'Stop after this many seconds' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand record" -l mode -d 'Depth mode `WIDTHxHEIGHT` (the device\'s modes are listed by `devices`); default: the device\'s current mode' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand record" -l fps -d 'Frame rate of the mode' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand record" -l unit-mm -d 'Depth unit: 1 mm or 0.1 mm counts' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand record" -l hfov-deg -d 'Horizontal field of view for the manifest\'s pinhole model, degrees (Astra: 58.4); a calibration file replaces it at measuring time' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand record" -l config -d 'The daemon configuration of this camera: its `[measure.disparity]` (baseline, sub-pixel steps, projector side) is written into the recording\'s `[extra.sensor]`, so that `measure` snaps depth as the daemon does [default: the Orbbec Astra\'s facts, 75 mm, 1/8 px, projector right; `[extra.sensor] source` says which was used]' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand record" -l force -d 'Replace an existing recording in OUT'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand record" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand fov" -l distance -d 'Perpendicular distance from the camera to the belt, mm' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand fov" -l mode -d 'Depth mode' -r -f -a "640x480\t'640×480 at up to 30 fps'
1280x1024\t'1280×1024 at up to 7 fps on the real sensor'"
complete -c treadgauge -n "__fish_treadgauge_using_subcommand fov" -l hfov-deg -d 'Horizontal field of view, degrees' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand fov" -l baseline-mm -d 'Projector–camera baseline, mm' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand fov" -l subpixel -d 'Disparity steps per pixel' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand fov" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand check-config" -l config -d 'The configuration file, as `run` and `teach-belt` take it' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand check-config" -s h -l help -d 'Print help'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand plc-status" -l unit -d 'Modbus unit id to address' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand plc-status" -l word-order -d 'Word order of 32/64-bit values, as the daemon\'s `plc.word_order`' -r -f -a "abcd\t''
cdab\t''"
complete -c treadgauge -n "__fish_treadgauge_using_subcommand plc-status" -l interval -d 'Seconds between reads with `--watch`' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand plc-status" -l json -d 'Print one JSON object (`{"diagnostics": …, "result": …}`) instead of text'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand plc-status" -l watch -d 'Read again every `--interval` until interrupted'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand plc-status" -s h -l help -d 'Print help'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand opcua-cert" -l config -d 'The daemon\'s configuration file; its `[opcua]` section places the certificate' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand opcua-cert" -l force -d 'Replace an existing certificate and key (clients must then trust the new one)'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand opcua-cert" -s h -l help -d 'Print help'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand stats" -l db -d 'The store file (`[store] path` of the daemon\'s configuration); opened read-only' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand stats" -l config -d 'The daemon\'s configuration file: the store is its `[store] path`' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand stats" -l recipe -d 'Only the results of this recipe id (required when the selection holds several)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand stats" -l last -d 'Only the newest N results (of the recipe, if given)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand stats" -l since -d 'Only the results whose frame is at or after TIME, RFC 3339 (e.g. `2026-12-15T06:00:00Z` or `2026-12-15T07:00:00+01:00`)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand stats" -l plot -d 'Write each dimension\'s control chart and histogram as DIR/<dimension>_imr.png and DIR/<dimension>_hist.png, and the same as .svg (DIR is created if needed)' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand stats" -l x-axis -d 'The charts\' x axis: the pieces\' numbers in production order, or their times (round clock times, the date in the axis title, pauses left as gaps)' -r -f -a "piece\t'The piece numbers'
time\t'The frames\' times'"
complete -c treadgauge -n "__fish_treadgauge_using_subcommand stats" -l json -d 'Print one JSON object instead of the table'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand stats" -l local-time -d 'With `--x-axis time`: label the clock in the local time zone (`TZ`) instead of UTC'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand stats" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand history" -l db -d 'The result store (`[store] path` of the daemon\'s configuration)' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand history" -l config -d 'The daemon\'s configuration file: the store is its `[store] path`' -r -F
complete -c treadgauge -n "__fish_treadgauge_using_subcommand history" -l since -d 'Results from this time on: RFC 3339 (`2026-12-15T06:00:00+01:00`, `…Z`) or a date (`2026-12-15`, from its start, UTC)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand history" -l until -d 'Results before this time: RFC 3339, or a date (`2026-12-15`: up to the end of that day, UTC)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand history" -l recipe -d 'Results judged against this recipe id only' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand history" -l limit -d 'The newest N results only (printed oldest first)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand history" -l separator -d 'The CSV\'s field separator, one ASCII character (`;` for a spreadsheet whose decimal mark is a comma)' -r
complete -c treadgauge -n "__fish_treadgauge_using_subcommand history" -l decimal -d 'The CSV\'s decimal mark in numbers: `point` (1.5) or `comma` (1,5)' -r -f -a "point\t'`1.5`'
comma\t'`1,5`'"
complete -c treadgauge -n "__fish_treadgauge_using_subcommand history" -l failed -d 'Failed pieces only'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand history" -l json -d 'One JSON object per line (the history\'s record: seq, piece_no, time, length_mm, …)'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand history" -l csv -d 'CSV with a header row, for a spreadsheet'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand history" -l local-time -d 'The CSV\'s time column in this machine\'s time zone (`TZ`), as `2026-12-15 07:00:00.123456` without an offset, which spreadsheets read as a date and time; the column is then named `local_time`. Without it the time is RFC 3339 in UTC'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand history" -l losses -d 'The store\'s recorded losses instead of results: results numbered that a damaged store does not hold (`behind_mark`), dropped from a full spill (`spill_overflow`), or pruned before a sink delivered them (`mqtt_backlog`); `--since`/`--until` select when they were recorded, `--limit` the newest N'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand history" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand info" -s h -l help -d 'Print help'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "synth" -d 'Write a synthetic recording of an Astra Pro–like camera over a belt, with ground truth'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "measure" -d 'Measure every frame of a recording: a table (or JSON lines), a summary with the errors against ground truth where the recording has it, optional PLY dumps and a PNG report'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "gauge-study" -d 'A type-1 gauge study from a recording of a master of known size: per dimension n, mean, s, bias, Cg and Cgk against the recipe\'s grade-1 tolerance; piece-level too on a conveyor recording; optional JSON and PNG (run chart and histogram)'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "run" -d 'Run the service: acquisition, measurement, piece tracking, Modbus TCP for the PLC'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "check-scale" -d 'Measure gauge blocks of known thickness and derive the depth scale correction'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "teach-belt" -d 'Teach the empty belt from the configured recording: its plane and a downsampled cloud, for measurement and the drift watch (`belt_reference` in the configuration)'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "teach-master" -d 'Teach the gauge\'s residual systematic error from a recording of a master piece of known size at 5–10 poses; prints the terms and leave-one-pose-out residuals, writes MASTER.toml'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "eval-denoise" -d 'Add the paper\'s noise types to a depth frame, run the statistical filter, and print PSNR before and after (against the noise-free depth when synth wrote it)'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "calibrate" -d 'Calibrate one camera or a depth/colour pair from checkerboard images, with the paper\'s corner retention; writes the calibration file `measure --calibration` and `run` read'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "devices" -d 'List the OpenNI2 devices (URI, vendor, name, USB ids, depth modes)'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "record" -d 'Record frames from an OpenNI2 device, `Dummy` or an `.oni` file into a recording'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "fov" -d 'What the camera covers at a mounting distance (paper Eq. 11), one pixel\'s size on the belt and the depth step there'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "check-config" -d 'Check a configuration file (and the recipe and recording it names) without running'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "plc-status" -d 'Read a running daemon\'s diagnostics and result block over Modbus TCP and print them in words (or JSON), once or with --watch'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "opcua-cert" -d 'Make the OPC UA server\'s certificate and key in `opcua.pki_dir` now rather than at the first start (refuses to replace them without --force); prints the thumbprint'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "stats" -d 'Process capability from the results history: per dimension n, mean, s within and overall, Cp, Cpk, Pp, Ppk against the recipe\'s grade-1 limits, grade shares and the I-MR control chart; optional JSON and PNG charts'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "history" -d 'The results history of a store: filtered by time, recipe and verdict; a table, JSON lines or CSV'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "info" -d 'Summarise a recording (device, camera model, frames, depth statistics, truth) and check every frame of it'
complete -c treadgauge -n "__fish_treadgauge_using_subcommand help; and not __fish_seen_subcommand_from synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help" -f -a "help" -d 'Print this message or the help of the given subcommand(s)'
