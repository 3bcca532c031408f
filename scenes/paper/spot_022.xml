<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="seed" value="0"/>
    <include filename="common.xml"/>
    <shape type="rectangle" id="spot_000">
        <transform name="to_world">
            <matrix value="0.0 0.013239528983831406 0.0 -0.4000000059604645 -0.013237684033811092 0.0 0.0 -0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_001">
        <transform name="to_world">
            <matrix value="0.0 0.013449379242956638 0.0 -0.4000000059604645 -0.013447564095258713 0.0 0.0 -0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_002">
        <transform name="to_world">
            <matrix value="0.0 0.013495645485818386 0.0 -0.4000000059604645 -0.013493838720023632 0.0 0.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_003">
        <transform name="to_world">
            <matrix value="0.0 0.013393191620707512 0.0 -0.4000000059604645 -0.013391375541687012 0.0 0.0 0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_004">
        <transform name="to_world">
            <matrix value="0.0 0.01330264937132597 0.0 -0.4000000059604645 -0.013301446102559566 0.0 0.0 0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_005">
        <transform name="to_world">
            <matrix value="0.0 0.01324038952589035 0.0 -0.5 -0.013238111510872841 0.0 0.0 -0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_006">
        <transform name="to_world">
            <matrix value="0.0 0.013436741195619106 0.0 -0.5 -0.013434497639536858 0.0 0.0 -0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_007">
        <transform name="to_world">
            <matrix value="0.0 0.013499869033694267 0.0 -0.5 -0.013497638516128063 0.0 0.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_008">
        <transform name="to_world">
            <matrix value="0.0 0.01343904621899128 0.0 -0.5 -0.013436810113489628 0.0 0.0 0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_009">
        <transform name="to_world">
            <matrix value="0.0 0.01327204704284668 0.0 -0.5 -0.013269788585603237 0.0 0.0 0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_010">
        <transform name="to_world">
            <matrix value="0.0 0.013241340406239033 0.0 -0.6000000238418579 -0.013238583691418171 0.0 0.0 -0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_011">
        <transform name="to_world">
            <matrix value="0.0 0.013425416313111782 0.0 -0.6000000238418579 -0.01342269778251648 0.0 0.0 -0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_012">
        <transform name="to_world">
            <matrix value="0.0 0.013499000109732151 0.0 -0.6000000238418579 -0.01349630020558834 0.0 0.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_013">
        <transform name="to_world">
            <matrix value="0.0 0.013468042016029358 0.0 -0.6000000238418579 -0.013465339317917824 0.0 0.0 0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_014">
        <transform name="to_world">
            <matrix value="0.0 0.013344748876988888 0.0 -0.6000000238418579 -0.013342027552425861 0.0 0.0 0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_015">
        <transform name="to_world">
            <matrix value="0.0 0.013242382556200027 0.0 -0.699999988079071 -0.013239101506769657 0.0 0.0 -0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_016">
        <transform name="to_world">
            <matrix value="0.0 0.013415379449725151 0.0 -0.699999988079071 -0.013412141241133213 0.0 0.0 -0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_017">
        <transform name="to_world">
            <matrix value="0.0 0.013495318591594696 0.0 -0.699999988079071 -0.013492102734744549 0.0 0.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_018">
        <transform name="to_world">
            <matrix value="0.0 0.013486101292073727 0.0 -0.699999988079071 -0.013482888229191303 0.0 0.0 0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_019">
        <transform name="to_world">
            <matrix value="0.0 0.013396297581493855 0.0 -0.699999988079071 -0.013393068686127663 0.0 0.0 0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_020">
        <transform name="to_world">
            <matrix value="0.0 0.013243514113128185 0.0 -0.800000011920929 -0.013239664025604725 0.0 0.0 -0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_021">
        <transform name="to_world">
            <matrix value="0.0 0.013406533747911453 0.0 -0.800000011920929 -0.013402731157839298 0.0 0.0 -0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_022">
        <transform name="to_world">
            <matrix value="0.0 0.013490144163370132 0.0 -0.800000011920929 -0.013486367650330067 0.0 0.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
        <emitter type="area" name="emitter">
            <texture type="bitmap" name="radiance">
                <string name="filename" value="textures/spot_022.exr"/>
                <boolean name="raw" value="true"/>
                <string name="wrap_mode" value="clamp"/>
            </texture>
        </emitter>
    </shape>
    <shape type="rectangle" id="spot_023">
        <transform name="to_world">
            <matrix value="0.0 0.013496944680809975 0.0 -0.800000011920929 -0.013493174687027931 0.0 0.0 0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_024">
        <transform name="to_world">
            <matrix value="0.0 0.013433071784675121 0.0 -0.800000011920929 -0.013429289683699608 0.0 0.0 0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
</scene>
