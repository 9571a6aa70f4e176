_treadgauge() {
    local i cur prev opts cmd
    COMPREPLY=()
    if [[ "${BASH_VERSINFO[0]}" -ge 4 ]]; then
        cur="$2"
    else
        cur="${COMP_WORDS[COMP_CWORD]}"
    fi
    prev="$3"
    cmd=""
    opts=""

    for i in "${COMP_WORDS[@]:0:COMP_CWORD}"
    do
        case "${cmd},${i}" in
            ",$1")
                cmd="treadgauge"
                ;;
            treadgauge,calibrate)
                cmd="treadgauge__subcmd__calibrate"
                ;;
            treadgauge,check-config)
                cmd="treadgauge__subcmd__check__subcmd__config"
                ;;
            treadgauge,check-scale)
                cmd="treadgauge__subcmd__check__subcmd__scale"
                ;;
            treadgauge,devices)
                cmd="treadgauge__subcmd__devices"
                ;;
            treadgauge,eval-denoise)
                cmd="treadgauge__subcmd__eval__subcmd__denoise"
                ;;
            treadgauge,fov)
                cmd="treadgauge__subcmd__fov"
                ;;
            treadgauge,gauge-study)
                cmd="treadgauge__subcmd__gauge__subcmd__study"
                ;;
            treadgauge,help)
                cmd="treadgauge__subcmd__help"
                ;;
            treadgauge,history)
                cmd="treadgauge__subcmd__history"
                ;;
            treadgauge,info)
                cmd="treadgauge__subcmd__info"
                ;;
            treadgauge,measure)
                cmd="treadgauge__subcmd__measure"
                ;;
            treadgauge,opcua-cert)
                cmd="treadgauge__subcmd__opcua__subcmd__cert"
                ;;
            treadgauge,plc-status)
                cmd="treadgauge__subcmd__plc__subcmd__status"
                ;;
            treadgauge,record)
                cmd="treadgauge__subcmd__record"
                ;;
            treadgauge,run)
                cmd="treadgauge__subcmd__run"
                ;;
            treadgauge,stats)
                cmd="treadgauge__subcmd__stats"
                ;;
            treadgauge,synth)
                cmd="treadgauge__subcmd__synth"
                ;;
            treadgauge,teach-belt)
                cmd="treadgauge__subcmd__teach__subcmd__belt"
                ;;
            treadgauge,teach-master)
                cmd="treadgauge__subcmd__teach__subcmd__master"
                ;;
            treadgauge__subcmd__help,calibrate)
                cmd="treadgauge__subcmd__help__subcmd__calibrate"
                ;;
            treadgauge__subcmd__help,check-config)
                cmd="treadgauge__subcmd__help__subcmd__check__subcmd__config"
                ;;
            treadgauge__subcmd__help,check-scale)
                cmd="treadgauge__subcmd__help__subcmd__check__subcmd__scale"
                ;;
            treadgauge__subcmd__help,devices)
                cmd="treadgauge__subcmd__help__subcmd__devices"
                ;;
            treadgauge__subcmd__help,eval-denoise)
                cmd="treadgauge__subcmd__help__subcmd__eval__subcmd__denoise"
                ;;
            treadgauge__subcmd__help,fov)
                cmd="treadgauge__subcmd__help__subcmd__fov"
                ;;
            treadgauge__subcmd__help,gauge-study)
                cmd="treadgauge__subcmd__help__subcmd__gauge__subcmd__study"
                ;;
            treadgauge__subcmd__help,help)
                cmd="treadgauge__subcmd__help__subcmd__help"
                ;;
            treadgauge__subcmd__help,history)
                cmd="treadgauge__subcmd__help__subcmd__history"
                ;;
            treadgauge__subcmd__help,info)
                cmd="treadgauge__subcmd__help__subcmd__info"
                ;;
            treadgauge__subcmd__help,measure)
                cmd="treadgauge__subcmd__help__subcmd__measure"
                ;;
            treadgauge__subcmd__help,opcua-cert)
                cmd="treadgauge__subcmd__help__subcmd__opcua__subcmd__cert"
                ;;
            treadgauge__subcmd__help,plc-status)
                cmd="treadgauge__subcmd__help__subcmd__plc__subcmd__status"
                ;;
            treadgauge__subcmd__help,record)
                cmd="treadgauge__subcmd__help__subcmd__record"
                ;;
            treadgauge__subcmd__help,run)
                cmd="treadgauge__subcmd__help__subcmd__run"
                ;;
            treadgauge__subcmd__help,stats)
                cmd="treadgauge__subcmd__help__subcmd__stats"
                ;;
            treadgauge__subcmd__help,synth)
                cmd="treadgauge__subcmd__help__subcmd__synth"
                ;;
            treadgauge__subcmd__help,teach-belt)
                cmd="treadgauge__subcmd__help__subcmd__teach__subcmd__belt"
                ;;
            treadgauge__subcmd__help,teach-master)
                cmd="treadgauge__subcmd__help__subcmd__teach__subcmd__master"
                ;;
            *)
                ;;
        esac
    done

    case "${cmd}" in
        treadgauge)
            opts="-h -V --help --version synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 1 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__calibrate)
            opts="-h --board --square-mm --images --left --right --retention --select --retention-step --distortion --subpix-half-window --seed --plot --json --out --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --board)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --square-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --images)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --left)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --right)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --retention)
                    COMPREPLY=($(compgen -W "nsga scan off" -- "${cur}"))
                    return 0
                    ;;
                --select)
                    COMPREPLY=($(compgen -W "inliers kept" -- "${cur}"))
                    return 0
                    ;;
                --retention-step)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --distortion)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --subpix-half-window)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --seed)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --plot)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__check__subcmd__config)
            opts="-h --config --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --config)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__check__subcmd__scale)
            opts="-h --block-mm --block2 --block2-mm --belt-distance-mm --out --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --block-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --block2)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --block2-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --belt-distance-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__devices)
            opts="-h --library --abi --open --json --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --library)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --abi)
                    COMPREPLY=($(compgen -W "debian orbbec" -- "${cur}"))
                    return 0
                    ;;
                --open)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__eval__subcmd__denoise)
            opts="-h --frame --seed --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --frame)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --seed)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__fov)
            opts="-h --distance --mode --hfov-deg --baseline-mm --subpixel --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --distance)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --mode)
                    COMPREPLY=($(compgen -W "640x480 1280x1024" -- "${cur}"))
                    return 0
                    ;;
                --hfov-deg)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --baseline-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --subpixel)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__gauge__subcmd__study)
            opts="-h --master-mm --recipe --tolerance --config --master --json --plot --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --master-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --recipe)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --tolerance)
                    COMPREPLY=($(compgen -W "grade1 recipe" -- "${cur}"))
                    return 0
                    ;;
                --config)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --master)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --plot)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help)
            opts="synth measure gauge-study run check-scale teach-belt teach-master eval-denoise calibrate devices record fov check-config plc-status opcua-cert stats history info help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__calibrate)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__check__subcmd__config)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__check__subcmd__scale)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__devices)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__eval__subcmd__denoise)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__fov)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__gauge__subcmd__study)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__help)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__history)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__info)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__measure)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__opcua__subcmd__cert)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__plc__subcmd__status)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__record)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__run)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__stats)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__synth)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__teach__subcmd__belt)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__help__subcmd__teach__subcmd__master)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__history)
            opts="-h --db --config --since --until --recipe --failed --limit --json --csv --separator --decimal --local-time --losses --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --db)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --config)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --since)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --until)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --recipe)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --limit)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --separator)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --decimal)
                    COMPREPLY=($(compgen -W "point comma" -- "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__info)
            opts="-h --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__measure)
            opts="-h --config --master --recipe --calibration --roi --json --pieces --no-timings --dump --report --report-frame --sor --baseline-mm --subpixel --no-snap --depth-scale --depth-offset-mm --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --config)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --master)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --recipe)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --calibration)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --roi)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --dump)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --report)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --report-frame)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --sor)
                    COMPREPLY=($(compgen -W "grid kdtree" -- "${cur}"))
                    return 0
                    ;;
                --baseline-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --subpixel)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --depth-scale)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --depth-offset-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__opcua__subcmd__cert)
            opts="-h --config --force --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --config)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__plc__subcmd__status)
            opts="-h --unit --word-order --json --watch --interval --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --unit)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --word-order)
                    COMPREPLY=($(compgen -W "abcd cdab" -- "${cur}"))
                    return 0
                    ;;
                --interval)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__record)
            opts="-h --library --abi --device --frames --seconds --mode --fps --unit-mm --hfov-deg --config --force --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --library)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --abi)
                    COMPREPLY=($(compgen -W "debian orbbec" -- "${cur}"))
                    return 0
                    ;;
                --device)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --frames)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --seconds)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --mode)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --fps)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --unit-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --hfov-deg)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --config)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__run)
            opts="-h --config --max-pieces --no-loop --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --config)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --max-pieces)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__stats)
            opts="-h --db --config --recipe --last --since --json --plot --x-axis --local-time --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --db)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --config)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --recipe)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --last)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --since)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --plot)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --x-axis)
                    COMPREPLY=($(compgen -W "piece time" -- "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__synth)
            opts="-h --mode --frames --fps --seed --distance-mm --tilt-x-deg --tilt-y-deg --camera-yaw-deg --hfov-deg --length-mm --width-mm --thickness-mm --yaw-deg --along-mm --across-mm --pieces --debris --conveyor --speed-mm-s --gap-mm --size-sigma --yaw-jitter-deg --across-jitter-mm --reject-every --ripple --ripple-period-s --speed-jitter --belt-mm --baseline-mm --projector --disparity-noise-px --subpixel --unit-mm --dropout --edge-hole --edge-mix --no-shadow --ideal --tilt-change-frame --tilt-change-deg --distortion --depth-scale --sensor --window --albedo-belt --albedo-rubber --reference-mm --min-score --uniqueness --extra-edge-px --extra-edge-side --tread --skive-deg --no-color --color --color-resolution --color-registered --color-exposure-ms --color-belt-albedo --color-jpeg-quality --color-max-delay-ms --color-miscal-deg --color-miscal-mm --true-depth --preview --preview-frame --compression --force --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --mode)
                    COMPREPLY=($(compgen -W "640x480 1280x1024" -- "${cur}"))
                    return 0
                    ;;
                --frames)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --fps)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --seed)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --distance-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --tilt-x-deg)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --tilt-y-deg)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --camera-yaw-deg)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --hfov-deg)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --length-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --width-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --thickness-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --yaw-deg)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --along-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --across-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --pieces)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --debris)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --speed-mm-s)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --gap-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --size-sigma)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --yaw-jitter-deg)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --across-jitter-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --reject-every)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --ripple)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --ripple-period-s)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --speed-jitter)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --baseline-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --projector)
                    COMPREPLY=($(compgen -W "right left" -- "${cur}"))
                    return 0
                    ;;
                --disparity-noise-px)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --subpixel)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --unit-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --dropout)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --edge-hole)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --edge-mix)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --tilt-change-frame)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --tilt-change-deg)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --distortion)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --depth-scale)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --sensor)
                    COMPREPLY=($(compgen -W "rules speckle" -- "${cur}"))
                    return 0
                    ;;
                --window)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --albedo-belt)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --albedo-rubber)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --reference-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --min-score)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --uniqueness)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --extra-edge-px)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --extra-edge-side)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --tread)
                    COMPREPLY=($(compgen -W "passenger" -- "${cur}"))
                    return 0
                    ;;
                --skive-deg)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --color-resolution)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --color-exposure-ms)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --color-belt-albedo)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --color-jpeg-quality)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --color-max-delay-ms)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --color-miscal-deg)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --color-miscal-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --preview)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --preview-frame)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --compression)
                    COMPREPLY=($(compgen -W "fast balanced high" -- "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__teach__subcmd__belt)
            opts="-h --config --frames --out --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --config)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --frames)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        treadgauge__subcmd__teach__subcmd__master)
            opts="-h --master-mm --config --out --help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --master-mm)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --config)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
    esac
}

if [[ "${BASH_VERSINFO[0]}" -eq 4 && "${BASH_VERSINFO[1]}" -ge 4 || "${BASH_VERSINFO[0]}" -gt 4 ]]; then
    complete -F _treadgauge -o nosort -o bashdefault -o default treadgauge
else
    complete -F _treadgauge -o bashdefault -o default treadgauge
fi
